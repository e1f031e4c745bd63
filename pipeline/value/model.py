"""The value network, its training and its published artifact.

`ValueModel` maps features (`pipeline.value.features`, normalised inside) through `members`
small networks, each with two heads: the discounted step-cost part of the remaining cost (in
log1p units, normalised) and the discounted crash indicator (a logit). Its prediction is

    V = expm1(mean of the cost heads) + crash_cost x mean of sigmoid(crash heads)    (N,)

and the members' spread of V is its uncertainty. Each member trains on its own bootstrap of
the training rows (an ensemble of one trains on them all).

The artifact is one folder published in one step (`pipeline.io.publish`): `value.pt` (plain
values and tensors: `torch.load(weights_only=True)`) and `manifest.json` (format, value id, the
SHA-256 of `value.pt`, and the layout it was trained on: feature names, state features, HDV
slots, discount, crash cost). `load_value` refuses a folder whose file does not match its
manifest, or whose layout is not the one the caller computes, naming the file and the key.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import numpy as np
import torch
from torch import nn

from pipeline.io import publish
from pipeline.predictors.artifact import MANIFEST, ArtifactError, folder_manifest
from pipeline.sim.features import STATE_FEATURES
from pipeline.value.features import feature_names

FORMAT = "crash-avoidance-value/1"
WEIGHTS = "value.pt"
MADE_BY = "train_value"


class ValueModel(nn.Module):
    """`members` MLPs (F -> hidden -> hidden -> 2) behind one input normalisation."""

    def __init__(self, vehicles: int, hidden: int, members: int, crash_cost: float, discount: float):
        super().__init__()
        self.vehicles, self.hidden, self.members, self.crash_cost, self.discount = vehicles, hidden, members, crash_cost, discount
        f = len(feature_names(vehicles))
        self.nets = nn.ModuleList(
            nn.Sequential(nn.Linear(f, hidden), nn.SiLU(), nn.Linear(hidden, hidden), nn.SiLU(), nn.Linear(hidden, 2)) for _ in range(members)
        )
        self.register_buffer("x_mean", torch.zeros(f))
        self.register_buffer("x_std", torch.ones(f))
        self.register_buffer("cost_mean", torch.zeros(()))
        self.register_buffer("cost_std", torch.ones(()))
        self._weights: list[np.ndarray] | None = None

    def spec(self) -> dict:
        return {"vehicles": self.vehicles, "hidden": self.hidden, "members": self.members, "crash_cost": self.crash_cost, "discount": self.discount}

    def fit_normaliser(self, features: np.ndarray, step_cost: np.ndarray) -> None:
        x, c = torch.as_tensor(features, dtype=torch.float32), torch.as_tensor(np.log1p(step_cost), dtype=torch.float32)
        self._weights = None
        self.x_mean.copy_(x.mean(0))
        self.x_std.copy_(x.std(0).clamp_min(1e-6))
        self.cost_mean.copy_(c.mean())
        self.cost_std.copy_(c.std().clamp_min(1e-6))

    def heads(self, features: torch.Tensor) -> torch.Tensor:
        """(N, F) raw features -> (members, N, 2): normalised log1p step cost, crash logit."""
        x = (features - self.x_mean) / self.x_std
        return torch.stack([net(x) for net in self.nets])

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
        out = _silu(h @ w2 + b2[:, None]) @ w3 + b3[:, None]  # (members, N, 2)
        log_step = out[..., 0] * c_std + c_mean
        crash = 1.0 / (1.0 + np.exp(-out[..., 1]))
        values = np.maximum(np.expm1(log_step), 0.0) + self.crash_cost * crash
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
    the mean training loss per epoch."""
    model.fit_normaliser(targets.features, targets.step_cost)
    x = torch.as_tensor(targets.features, dtype=torch.float32)
    cost = (torch.as_tensor(np.log1p(targets.step_cost), dtype=torch.float32) - model.cost_mean) / model.cost_std
    crash = torch.as_tensor(targets.crash, dtype=torch.float32)
    n = len(x)
    rows = [torch.arange(n) if model.members == 1 else torch.randint(n, (n,), generator=generator) for _ in range(model.members)]
    optimiser = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=weight_decay)
    bce = nn.BCEWithLogitsLoss()
    losses = []
    model.train()
    for _ in range(epochs):
        orders = [r[torch.randperm(n, generator=generator)] for r in rows]
        total, batches = 0.0, 0
        for start in range(0, n, batch_size):
            loss = 0.0
            for net, order in zip(model.nets, orders):
                idx = order[start:start + batch_size]
                out = net((x[idx] - model.x_mean) / model.x_std)
                loss = loss + nn.functional.mse_loss(out[:, 0], cost[idx]) + bce(out[:, 1], crash[idx])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total, batches = total + loss.item() / model.members, batches + 1
        losses.append(total / batches)
    model.eval()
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


def check_stored_sizes(payload: dict, path: Path) -> None:
    """Before the network is built: its recorded `members` and `hidden` are those of the weights
    the file stores, so a file (and a manifest edited to match) cannot ask for a larger network."""
    state = payload.get("state_dict") if isinstance(payload.get("state_dict"), dict) else {}
    stored = {int(m.group(1)) for key in state if (m := re.match(r"^nets\.(\d+)\.", str(key)))}
    first = state.get("nets.0.0.weight")
    sizes = {"members": len(stored), "hidden": int(first.shape[0]) if torch.is_tensor(first) and first.dim() == 2 else None}
    for key, size in sizes.items():
        if payload.get(key) != size or isinstance(payload.get(key), bool):
            raise ArtifactError(f"{path}: the recorded {key} ({payload.get(key)!r}) is not that of the weights it stores ({size}); "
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
    for key in ("format", "value_id", "features", "state_features", "vehicles", "hidden", "members", "crash_cost", "discount"):
        if payload.get(key) != manifest.get(key):
            raise ArtifactError(f"{path}: {key} is {payload.get(key)!r} but its manifest says {manifest.get(key)!r}; retrain (stage `{MADE_BY}`)")
    check_stored_sizes(payload, path)
    try:
        model = ValueModel(payload["vehicles"], payload["hidden"], payload["members"], payload["crash_cost"], payload["discount"])
        model.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise ArtifactError(f"{path}: the weights do not fit the recorded network ({e}); retrain (stage `{MADE_BY}`)") from None
    bad = [k for k, v in model.state_dict().items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if bad:
        raise ArtifactError(f"{path}: non-finite (NaN or inf) values in {bad}; retrain (stage `{MADE_BY}`)")
    model.eval()
    return model
