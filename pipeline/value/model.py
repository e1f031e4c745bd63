"""The value network, its training and its published artifact.

`ValueModel` maps features (`pipeline.value.features`, normalised inside) through `members`
small networks, each with two heads: the discounted step-cost part of the remaining cost (in
log1p units, normalised) and the discounted crash indicator (a logit). Its prediction is

    V = expm1(mean of the cost heads) + crash_cost x mean of sigmoid(crash heads)    (N,)

and the members' spread of V is its uncertainty. Each member trains on its own bootstrap of
the training rows (an ensemble of one trains on them all).

With `actions` = 9 (`value.kind=fitted_q`) each member has the two heads per action, Q(s, a), and
`train_fitted_q` fits them by fitted Q iteration; then each member's value is
V_m(s) = min_a [expm1(cost head) + crash_cost x sigmoid(crash head)], the prediction is the mean of
the V_m and the spread their standard deviation.

The artifact is one folder published in one step (`pipeline.io.publish`): `value.pt` (plain
values and tensors: `torch.load(weights_only=True)`) and `manifest.json` (format, value id, the
SHA-256 of `value.pt`, and the layout it was trained on: feature names, state features, HDV
slots, discount, crash cost). `load_value` refuses a folder whose file does not match its
manifest, or whose layout is not the one the caller computes, naming the file and the key.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import torch
from torch import nn

from pipeline.io import publish
from pipeline.predictors.artifact import MANIFEST, ArtifactError, folder_manifest, stored_members
from pipeline.sim.features import STATE_FEATURES
from pipeline.value.features import feature_names

FORMAT = "crash-avoidance-value/1"
WEIGHTS = "value.pt"
MADE_BY = "train_value"


class ValueModel(nn.Module):
    """`members` MLPs (F -> hidden -> hidden -> 2 x actions) behind one input normalisation."""

    def __init__(self, vehicles: int, hidden: int, members: int, crash_cost: float, discount: float, actions: int = 1):
        super().__init__()
        self.vehicles, self.hidden, self.members, self.crash_cost, self.discount = vehicles, hidden, members, crash_cost, discount
        self.actions = actions
        f = len(feature_names(vehicles))
        self.nets = nn.ModuleList(
            nn.Sequential(nn.Linear(f, hidden), nn.SiLU(), nn.Linear(hidden, hidden), nn.SiLU(), nn.Linear(hidden, 2 * actions))
            for _ in range(members)
        )
        self.register_buffer("x_mean", torch.zeros(f))
        self.register_buffer("x_std", torch.ones(f))
        self.register_buffer("cost_mean", torch.zeros(()))
        self.register_buffer("cost_std", torch.ones(()))
        self._weights: list[np.ndarray] | None = None

    def spec(self) -> dict:
        return {"vehicles": self.vehicles, "hidden": self.hidden, "members": self.members, "crash_cost": self.crash_cost,
                "discount": self.discount, "actions": self.actions}  # fmt: skip

    def fit_normaliser(self, features: np.ndarray, step_cost: np.ndarray) -> None:
        x, c = torch.as_tensor(features, dtype=torch.float32), torch.as_tensor(np.log1p(step_cost), dtype=torch.float32)
        self._weights = None
        self.x_mean.copy_(x.mean(0))
        self.x_std.copy_(x.std(0).clamp_min(1e-6))
        self.cost_mean.copy_(c.mean())
        self.cost_std.copy_(c.std().clamp_min(1e-6))

    def heads(self, features: torch.Tensor) -> torch.Tensor:
        """(N, F) raw features -> (members, N, 2) (or (members, N, actions, 2) for a Q):
        normalised log1p step cost, crash logit."""
        x = (features - self.x_mean) / self.x_std
        out = torch.stack([net(x) for net in self.nets])
        return out if self.actions == 1 else out.reshape(*out.shape[:-1], self.actions, 2)

    def parts(self, out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Heads (..., 2) -> the two parts they predict (...): the step cost and the discounted crash."""
        return torch.expm1(out[..., 0] * self.cost_std + self.cost_mean).clamp_min(0.0), torch.sigmoid(out[..., 1])

    def costs(self, out: torch.Tensor) -> torch.Tensor:
        """Heads (..., 2) -> the remaining cost they predict (...): step cost + crash_cost x crash."""
        step, crash = self.parts(out)
        return step + self.crash_cost * crash

    def predict(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., F) -> (V (...), the members' spread of V (...)). In numpy, on weights copied
        once (a planner asks a few times a decision, for a few dozen states: torch's per-call
        overhead would be most of the time)."""
        if self._weights is None:
            self._weights = [t.detach().double().numpy().copy() for t in self._stacked()]
        x_mean, x_std, w1, b1, w2, b2, w3, b3, c_mean, c_std = self._weights
        shape = features.shape[:-1]
        x = (features.reshape(-1, features.shape[-1]) - x_mean) / x_std
        h = _silu(x @ w1 + b1[:, None])  # (members, N, hidden)
        out = _silu(h @ w2 + b2[:, None]) @ w3 + b3[:, None]  # (members, N, 2 x actions)
        out = out.reshape(*out.shape[:-1], self.actions, 2)
        log_step = out[..., 0] * c_std + c_mean
        crash = 1.0 / (1.0 + np.exp(-out[..., 1]))
        values = np.maximum(np.expm1(log_step), 0.0) + self.crash_cost * crash  # (members, N, actions)
        if self.actions > 1:  # a Q: each member's value is its best action's
            values = values.min(-1)
            return values.mean(0).reshape(shape), values.std(0).reshape(shape)
        values, log_step, crash = values[..., 0], log_step[..., 0], crash[..., 0]
        mean = np.maximum(np.expm1(log_step.mean(0)), 0.0) + self.crash_cost * crash.mean(0)
        return mean.reshape(shape), values.std(0).reshape(shape)

    def _stacked(self) -> list[torch.Tensor]:
        """The normalisation and the members' layers stacked on a member axis (weights as (in, out))."""
        layers = [[net[i] for net in self.nets] for i in (0, 2, 4)]
        stacked = []
        for layer in layers:
            stacked += [torch.stack([m.weight.T for m in layer]), torch.stack([m.bias for m in layer])]
        return [self.x_mean, self.x_std, *stacked, self.cost_mean, self.cost_std]

    def train(self, mode: bool = True):
        self._weights = None  # copied anew at the next prediction
        return super().train(mode)


def _silu(x: np.ndarray) -> np.ndarray:
    return x / (1.0 + np.exp(-x))


def train_value(model: ValueModel, targets, *, epochs: int, batch_size: int, lr: float, weight_decay: float,
                generator: torch.Generator) -> list[float]:  # fmt: skip
    """Fit every member on its bootstrap of `targets` (`pipeline.value.targets.Targets`); returns
    the mean training loss per epoch. A Q (`actions` > 1) fits the heads of the actions taken."""
    fit = _Fit(model, targets, lr=lr, weight_decay=weight_decay, batch_size=batch_size, generator=generator)
    losses = fit(*fit.monte_carlo(targets), epochs)
    model.eval()
    return losses


def train_fitted_q(model: ValueModel, targets, *, iterations: int, epochs: int, batch_size: int, lr: float,
                   weight_decay: float, generator: torch.Generator) -> list[float]:  # fmt: skip
    """Fitted Q iteration over the recorded transitions of `targets`: the taken actions' heads
    start at the realised remaining cost (`train_value`'s Monte Carlo targets, `epochs` //
    (iterations + 1) epochs), then `iterations` times each member's targets become

        step: c_{t+1} + gamma x its step head at (s_{t+1}, a*)    crash: [crash at t+1] + gamma x its crash head there

    with a* the member's own cheapest action at s_{t+1} (nothing after an episode's last state),
    and it trains as many epochs on them. Returns the mean training loss per epoch."""
    if model.actions < 2:
        raise ValueError(f"fitted Q needs a Q (actions > 1), got actions={model.actions}")
    per_round = max(1, epochs // (iterations + 1))
    fit = _Fit(model, targets, lr=lr, weight_decay=weight_decay, batch_size=batch_size, generator=generator)
    x = fit.x
    losses = fit(*fit.monte_carlo(targets), per_round)
    next_row = torch.as_tensor(targets.next_row, dtype=torch.long)
    has_next = next_row >= 0
    next_cost = torch.as_tensor(targets.next_cost, dtype=torch.float32)
    next_crash = torch.as_tensor(targets.next_crash, dtype=torch.float32)
    for _ in range(iterations):
        with torch.no_grad():
            out = model.heads(x[next_row.clamp_min(0)])  # (members, N, actions, 2)
            best = model.costs(out).argmin(-1, keepdim=True)  # (members, N, 1)
            chosen = torch.gather(out, 2, best[..., None].expand(-1, -1, 1, 2))[:, :, 0]  # (members, N, 2)
            later_step, later_crash = model.parts(chosen)
            step = next_cost + model.discount * torch.where(has_next, later_step, 0.0)
            crash = (next_crash + model.discount * torch.where(has_next, later_crash, 0.0)).clamp(0.0, 1.0)
        losses += fit(_normalised_cost(model, step), crash, per_round)
    model.eval()
    return losses


def _normalised_cost(model: ValueModel, step_cost) -> torch.Tensor:
    """Step costs -> the cost head's units (log1p taken in float64, as the normaliser's)."""
    log = np.log1p(np.asarray(step_cost.double() if torch.is_tensor(step_cost) else step_cost, dtype=np.float64))
    return (torch.as_tensor(log, dtype=torch.float32) - model.cost_mean) / model.cost_std


class _Fit:
    """Epochs of minibatch training of every member on its own bootstrap of the rows of `targets`
    (the normaliser fitted to them first): the heads of the action taken at each row (the only
    ones for a value) against targets (members, N)."""

    def __init__(self, model: ValueModel, targets, *, lr: float, weight_decay: float, batch_size: int, generator: torch.Generator):
        model.fit_normaliser(targets.features, targets.step_cost)
        self.model, self.batch_size, self.generator = model, batch_size, generator
        self.x = torch.as_tensor(targets.features, dtype=torch.float32)
        n = len(self.x)
        self.rows = [torch.arange(n) if model.members == 1 else torch.randint(n, (n,), generator=generator) for _ in range(model.members)]
        self.optimiser = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=weight_decay)
        self.action = torch.as_tensor(targets.action, dtype=torch.long)
        self.bce = nn.BCEWithLogitsLoss()

    def monte_carlo(self, targets) -> tuple[torch.Tensor, torch.Tensor]:
        """The realised remaining cost's two parts as every member's targets (members, N)."""
        shape = (self.model.members, len(self.x))
        return _normalised_cost(self.model, targets.step_cost).expand(shape), torch.as_tensor(targets.crash, dtype=torch.float32).expand(shape)

    def __call__(self, cost: torch.Tensor, crash: torch.Tensor, epochs: int) -> list[float]:
        model, n = self.model, len(self.x)
        losses = []
        model.train()
        for _ in range(epochs):
            orders = [r[torch.randperm(n, generator=self.generator)] for r in self.rows]
            total, batches = 0.0, 0
            for start in range(0, n, self.batch_size):
                loss = 0.0
                for m, (net, order) in enumerate(zip(model.nets, orders)):
                    idx = order[start:start + self.batch_size]
                    out = net((self.x[idx] - model.x_mean) / model.x_std)
                    if model.actions > 1:
                        out = out.reshape(len(idx), model.actions, 2)[torch.arange(len(idx)), self.action[idx]]
                    loss = loss + nn.functional.mse_loss(out[:, 0], cost[m, idx]) + self.bce(out[:, 1], crash[m, idx])
                self.optimiser.zero_grad()
                loss.backward()
                self.optimiser.step()
                total, batches = total + loss.item() / model.members, batches + 1
            losses.append(total / batches)
        return losses


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def value_id_of(model: ValueModel) -> str:
    """A content id: the same weights give the same id."""
    h = hashlib.sha256()
    for key, value in sorted(model.state_dict().items()):
        h.update(key.encode())
        h.update(value.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def layout(vehicles: int) -> dict:
    """What a value artifact must have been trained on to be read by this code."""
    return {"features": feature_names(vehicles), "state_features": list(STATE_FEATURES), "vehicles": vehicles}


def save_value(model: ValueModel, folder: Path | str, meta: dict | None = None) -> Path:
    """Publish `value.pt` and its manifest as one folder (swapped in whole); refused if a weight
    is not finite."""
    bad = [k for k, v in model.state_dict().items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if bad:
        raise ArtifactError(f"{folder}: value not published, non-finite (NaN or inf) values in {bad}")
    value_id = value_id_of(model)
    record = {"format": FORMAT, "value_id": value_id, **layout(model.vehicles), **model.spec()}
    payload = {**record, "state_dict": {k: v.detach().clone() for k, v in model.state_dict().items()},
               "meta": {k: v for k, v in (meta or {}).items() if isinstance(v, (str, int, float, bool))}}  # fmt: skip
    with publish(folder, directory=True) as out:
        torch.save(payload, out.tmp / WEIGHTS)
        manifest = {**record, "files": {WEIGHTS: _sha256(out.tmp / WEIGHTS)}}
        (out.tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True))
    return out.path


def read_value_manifest(folder: Path | str) -> dict:
    """The value folder's manifest; refuses a folder that is missing or is not a value artifact."""
    return folder_manifest(folder, FORMAT, folder_kind="value", published="value", holds=WEIGHTS, made_by=MADE_BY)


def check_value(folder: Path | str) -> dict:
    """Before any work: the folder is a published value whose layout this code computes."""
    manifest = read_value_manifest(folder)
    vehicles = manifest.get("vehicles")
    expected = layout(vehicles if isinstance(vehicles, int) and vehicles > 0 else 0)
    for key, value in expected.items():
        if manifest.get(key) != value:
            raise ArtifactError(f"{Path(folder) / MANIFEST}: the value's {key} is {manifest.get(key)!r} but {value!r} is expected "
                                f"here; retrain it (stage `{MADE_BY}`)")  # fmt: skip
    return manifest


def recorded_actions(payload: dict):
    """The value's recorded actions: 1 for a value that records none (a state value)."""
    return payload.get("actions", 1)


def check_stored_sizes(payload: dict, path: Path) -> None:
    """Before the network is built: its recorded `members` and `hidden` are those of the weights
    the file stores, so a file (and a manifest edited to match) cannot ask for a larger network."""
    state = payload.get("state_dict") if isinstance(payload.get("state_dict"), dict) else {}
    first, last = state.get("nets.0.0.weight"), state.get("nets.0.4.weight")
    rows = {name: int(w.shape[0]) if torch.is_tensor(w) and w.dim() == 2 else None for name, w in (("first", first), ("last", last))}
    sizes = {"members": stored_members(state, "nets"), "hidden": rows["first"], "actions": None if rows["last"] is None else rows["last"] // 2}
    recorded = {**payload, "actions": recorded_actions(payload)}
    for key, size in sizes.items():
        if recorded.get(key) != size or isinstance(recorded.get(key), bool):
            raise ArtifactError(f"{path}: the recorded {key} ({recorded.get(key)!r}) is not that of the weights it stores ({size}); "
                                f"refused; retrain (stage `{MADE_BY}`)")  # fmt: skip


def load_value(folder: Path | str) -> ValueModel:
    """The published value in `folder`, checked against its manifest and the current layout."""
    folder = Path(folder)
    manifest = check_value(folder)
    path = folder / WEIGHTS
    if not path.is_file() or _sha256(path) != manifest.get("files", {}).get(WEIGHTS):
        raise ArtifactError(f"{path}: does not match {folder / MANIFEST} (missing or changed since publishing); retrain (stage `{MADE_BY}`)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - torch raises many types for corrupt files
        raise ArtifactError(f"{path}: not a readable value artifact: {e}") from None
    for key in ("format", "value_id", "features", "state_features", "vehicles", "hidden", "members", "crash_cost", "discount", "actions"):
        if payload.get(key) != manifest.get(key):
            raise ArtifactError(f"{path}: {key} is {payload.get(key)!r} but its manifest says {manifest.get(key)!r}; retrain (stage `{MADE_BY}`)")
    check_stored_sizes(payload, path)
    try:
        model = ValueModel(payload["vehicles"], payload["hidden"], payload["members"], payload["crash_cost"], payload["discount"],
                           recorded_actions(payload))  # fmt: skip
        model.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise ArtifactError(f"{path}: the weights do not fit the recorded network ({e}); retrain (stage `{MADE_BY}`)") from None
    bad = [k for k, v in model.state_dict().items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if bad:
        raise ArtifactError(f"{path}: non-finite (NaN or inf) values in {bad}; retrain (stage `{MADE_BY}`)")
    model.eval()
    return model
