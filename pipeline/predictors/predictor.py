"""`Predictor`: a network plus the normalisation and delta targets around it.

Input of one sample: the vehicle's states X[t-w+1..t] (w x 6: x, y, vx, vy, ax, ay) and,
for the CAV, its commands C[t-w+1..t] (w x 3: throttle, steering, brake; C[t] belongs to
the action being evaluated). The network sees positions relative to the last position
(translation invariance: the authors' nets failed on raw absolute coordinates), every
feature standardised, and predicts the standardised delta X[t+1] - X[t].

The planner only uses `predict` (one step for a batch) and `rollout` (roll windows forward
for H steps), whichever network is inside.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from pipeline import components

N_STATE = 6
N_CONTROL = 3


class Predictor(nn.Module):
    """`kind` names the pair (its folder, its registered model); `net` is the network's
    `_target_` node (`predictor.net`, e.g. `{"_target_": "pipeline.predictors.models.FCN",
    "hidden": 64}`), stored in the artifact so that loading rebuilds the same network."""

    def __init__(self, kind: str, agent: str, window: int, net: dict):
        super().__init__()
        if agent not in ("cav", "hdv"):
            raise ValueError(f"agent must be 'cav' or 'hdv', got {agent!r}")
        self.kind, self.agent, self.window, self.net_config = kind, agent, window, dict(net)
        self.in_features = N_STATE + (N_CONTROL if agent == "cav" else 0)
        self.net = self._make_net()
        self.register_buffer("in_mean", torch.zeros(self.in_features, dtype=torch.float64))
        self.register_buffer("in_std", torch.ones(self.in_features, dtype=torch.float64))
        self.register_buffer("out_mean", torch.zeros(N_STATE, dtype=torch.float64))
        self.register_buffer("out_std", torch.ones(N_STATE, dtype=torch.float64))

    def build_net(self, out_features: int = N_STATE) -> nn.Module:
        """A network of `net_config`, given its run-time arguments (`window`, `in_features`,
        and `out_features` for the networks that take it)."""
        provide = {"window": lambda: self.window, "in_features": lambda: self.in_features, "out_features": lambda: out_features}
        return components.build(self.net_config, "predictor.net", provide)

    def _make_net(self) -> nn.Module:
        """`self.net`: (B, w, F) normalised windows -> (B, 6) normalised deltas (an ensemble
        builds its members here)."""
        return self.build_net()

    @property
    def uses_controls(self) -> bool:
        return self.agent == "cav"

    # --- representation ------------------------------------------------------------------
    @staticmethod
    def features(states: torch.Tensor, controls: torch.Tensor | None) -> torch.Tensor:
        """(B, w, 6) [+ (B, w, 3)] -> (B, w, F) with positions relative to the last one."""
        rel = states.clone()
        rel[..., 0:2] = states[..., 0:2] - states[:, -1:, 0:2]
        return rel if controls is None else torch.cat([rel, controls], dim=-1)

    def fit_normaliser(self, states: np.ndarray, controls: np.ndarray | None, target: np.ndarray) -> None:
        feats = self.features(torch.as_tensor(states), None if controls is None else torch.as_tensor(controls))
        flat = feats.reshape(-1, feats.shape[-1])
        delta = torch.as_tensor(target) - torch.as_tensor(states[:, -1])
        self.in_mean.copy_(flat.mean(0))
        self.in_std.copy_(_safe_std(flat))
        self.out_mean.copy_(delta.mean(0))
        self.out_std.copy_(_safe_std(delta))

    def normalised_inputs(self, states: torch.Tensor, controls: torch.Tensor | None) -> torch.Tensor:
        feats = self.features(states, controls)
        return ((feats - self.in_mean) / self.in_std).float()

    def normalised_targets(self, states: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return ((target - states[:, -1]) - self.out_mean) / self.out_std

    # --- prediction ------------------------------------------------------------------------
    def forward(self, states: torch.Tensor, controls: torch.Tensor | None = None) -> torch.Tensor:
        """Next state (B, 6) float64 from windows (B, w, 6) [and commands (B, w, 3)]."""
        z = self.net(self.normalised_inputs(states, controls)).double()
        return states[:, -1] + z * self.out_std + self.out_mean

    @torch.inference_mode()
    def predict(self, states: np.ndarray, controls: np.ndarray | None = None) -> np.ndarray:
        """numpy in, numpy out: next states (B, 6)."""
        self._check_inputs(states, controls)
        c = None if controls is None else torch.as_tensor(_writable(controls), dtype=torch.float64)
        return self(torch.as_tensor(_writable(states), dtype=torch.float64), c).numpy()

    @torch.inference_mode()
    def stepper(self):
        """A one-step function for the planner's hot loop, equal to `predict` without checks:
        (B, w, 6) states [, (B, w, 3) commands] -> (B, 6) numpy. linreg and fcn run as plain
        numpy matrix products (float64, a `NumpyChain`, which also rolls out whole horizons);
        other networks go through torch."""
        layers = numpy_layers(self.net)
        if layers is None:
            return lambda states, controls=None: self.predict(states, controls)
        return NumpyChain(layers, *self._numpy_normaliser())

    def numpy_normalisation(self):
        """(inputs, next_states) in numpy float64: windows (B, w, 6) [+ (B, w, 3)] -> the
        flattened normalised input (B, w F); (windows, normalised deltas (B, 6)) -> next states."""
        chain = NumpyChain([], *self._numpy_normaliser())
        return chain.inputs, chain.next_states

    def _numpy_normaliser(self) -> tuple[np.ndarray, ...]:
        return tuple(b.numpy().copy() for b in (self.in_mean, self.in_std, self.out_mean, self.out_std))

    def rollout(
        self,
        states: np.ndarray,
        past_controls: np.ndarray | None = None,
        future_controls: np.ndarray | None = None,
        horizon: int | None = None,
        step=None,
    ) -> np.ndarray:
        """Open-loop rollout, feeding predictions back into the window.

        states: (B, w, 6) history; CAV: past_controls (B, w-1, 3) commands of the history's
        first w-1 steps and future_controls (B, H, 3) the commands to evaluate; HDV: horizon H.
        `step` is a ready `stepper()` (built here if None). Returns (B, H, 6) for t+1..t+H.
        """
        step = step or self.stepper()
        if self.uses_controls:
            if past_controls is None or future_controls is None:
                raise ValueError("the CAV predictor needs past_controls and future_controls")
            c_hist = np.asarray(past_controls, dtype=np.float64)
            horizon = future_controls.shape[1]
        elif horizon is None:
            raise ValueError("the HDV predictor needs a horizon")
        s = np.asarray(states, dtype=np.float64)
        if isinstance(step, NumpyChain):
            return step.rollout(s, c_hist if self.uses_controls else None, future_controls, horizon)
        out = np.empty((len(s), horizon, N_STATE))
        for k in range(horizon):
            c = np.concatenate([c_hist, future_controls[:, k : k + 1]], axis=1) if self.uses_controls else None
            out[:, k] = step(s, c)
            s = np.concatenate([s[:, 1:], out[:, k : k + 1]], axis=1)
            if self.uses_controls:
                c_hist = c[:, 1:]
        return out

    def rollout_particles(
        self,
        states: np.ndarray,
        past_controls: np.ndarray | None = None,
        future_controls: np.ndarray | None = None,
        horizon: int | None = None,
        *,
        particles: int = 1,
        propagation: str = "expectation",
        rng: np.random.Generator | None = None,
        step=None,
    ) -> np.ndarray:
        """`rollout` with a particle axis first: (P', B, H, 6). A deterministic predictor has one
        future whatever `particles` and `propagation` ask: P' = 1 (it broadcasts against the
        P particles of a stochastic model). Ensembles (PETS-style propagation) override this."""
        return self.rollout(states, past_controls, future_controls, horizon, step=step)[None]

    def draws(self, propagation: str) -> bool:
        """Whether `rollout_particles` with this `propagation` draws from its rng: one future,
        never."""
        return False

    def _check_inputs(self, states: np.ndarray, controls: np.ndarray | None) -> None:
        if states.ndim != 3 or states.shape[1:] != (self.window, N_STATE):
            raise ValueError(f"{self.agent} predictor expects states (B, {self.window}, {N_STATE}), got {states.shape}")
        if self.uses_controls and (controls is None or controls.shape[1:] != (self.window, N_CONTROL)):
            got = None if controls is None else controls.shape
            raise ValueError(f"cav predictor expects controls (B, {self.window}, {N_CONTROL}), got {got}")


class NumpyChain:
    """A `LINEAR_CHAIN` network (linreg, fcn) with its normalisation, as float64 numpy: calling
    it is one step, (B, w, 6) states [, (B, w, 3) commands] -> (B, 6) next states; `rollout`
    rolls a batch out for `horizon` steps on one preallocated buffer of states and normalised
    features. Each window's inputs are the same numbers as stepping and re-stacking windows
    gives (the same elementwise operations, the same contiguous (B, w F) matrix into the same
    products), so both agree bit for bit (tests/predictors/test_predictors.py); the buffer
    normalises each velocity, acceleration and command once instead of w times and re-stacks
    no windows (the CAV's 20-step rollout of 39 plans: 3.7 -> 2.9 ms, mostly the products)."""

    def __init__(self, layers, in_mean: np.ndarray, in_std: np.ndarray, out_mean: np.ndarray, out_std: np.ndarray):
        self.layers, self.in_mean, self.in_std, self.out_mean, self.out_std = layers, in_mean, in_std, out_mean, out_std

    def inputs(self, states: np.ndarray, controls: np.ndarray | None = None) -> np.ndarray:
        feats = states.copy()
        feats[..., 0:2] -= states[:, -1:, 0:2]
        if controls is not None:
            feats = np.concatenate([feats, controls], axis=-1)
        return ((feats - self.in_mean) / self.in_std).reshape(len(states), -1)

    def next_states(self, states: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Windows (B, w, 6) and normalised deltas (B, 6) -> next states (B, 6)."""
        return states[:, -1] + z * self.out_std + self.out_mean

    def __call__(self, states: np.ndarray, controls: np.ndarray | None = None) -> np.ndarray:
        return self.next_states(states, run_layers(self.layers, self.inputs(states, controls)))

    def rollout(self, states: np.ndarray, past_controls: np.ndarray | None, future_controls: np.ndarray | None, horizon: int) -> np.ndarray:
        """(B, w, 6) windows [, (B, w-1, 3) past and (B, H, 3) future commands] -> (B, H, 6)."""
        b, w, _ = states.shape
        mean, std = self.in_mean, self.in_std
        buf = np.empty((b, w + horizon, N_STATE))  # the windows' states, then the predictions
        buf[:, :w] = states
        rest = np.empty((b, w + horizon, N_STATE - 2))  # normalised velocities and accelerations
        rest[:, :w] = (states[..., 2:] - mean[2:N_STATE]) / std[2:N_STATE]
        x = np.empty((b, w, len(mean)))  # one window's normalised inputs
        commands = None
        if future_controls is not None:
            commands = (np.concatenate([past_controls, future_controls], axis=1) - mean[N_STATE:]) / std[N_STATE:]
        for k in range(horizon):
            last = k + w - 1
            x[..., 0:2] = ((buf[:, k : k + w, 0:2] - buf[:, last : last + 1, 0:2]) - mean[0:2]) / std[0:2]
            x[..., 2:N_STATE] = rest[:, k : k + w]
            if commands is not None:
                x[..., N_STATE:] = commands[:, k : k + w]
            buf[:, last + 1] = self.next_states(buf[:, k : last + 1], run_layers(self.layers, x.reshape(b, -1)))
            rest[:, last + 1] = (buf[:, last + 1, 2:] - mean[2:N_STATE]) / std[2:N_STATE]
        return buf[:, w:]


def numpy_layers(net: nn.Module) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """(W^T, b) float64 of a `LINEAR_CHAIN` network's Linear layers in order; None otherwise."""
    if not getattr(net, "LINEAR_CHAIN", False):
        return None
    return [(m.weight.double().numpy().T.copy(), m.bias.double().numpy().copy()) for m in net.modules() if isinstance(m, nn.Linear)]


def run_layers(layers: list[tuple[np.ndarray, np.ndarray]], z: np.ndarray) -> np.ndarray:
    """The chain on (B, in) inputs: Linear, ReLU, ..., Linear."""
    for i, (w, b) in enumerate(layers):
        z = z @ w + b
        if i < len(layers) - 1:
            np.maximum(z, 0.0, out=z)
    return z


def _writable(a: np.ndarray) -> np.ndarray:
    """`a`, or a copy when it is read-only (a broadcast view): torch warns on read-only arrays."""
    return a if a.flags.writeable else a.copy()


def _safe_std(x: torch.Tensor) -> torch.Tensor:
    std = x.std(0)
    return torch.where(std > 1e-8, std, torch.ones_like(std))
