"""Ensembles of predictors, as PETS (Chua et al. 2018; mbrl-lib's `GaussianMLP` and
`ModelEnv`): `members` networks of one architecture (`predictor.net`, the base option's
node) behind one normalisation, each fitted on its own bootstrap of the training windows
(`pipeline.predictors.trainer.train_predictor`).

- Deterministic members predict a normalised delta; probabilistic members
  (`predictor.probabilistic=true`) a Gaussian over it: the network is built with
  `out_features=12`, the mean and a log-variance soft-clamped between learned bounds
  (`min_logvar` < `max_logvar`, mbrl-lib's soft clamp), trained by negative log-likelihood.
- `predict`, `rollout` and `forward` give the expectation: the mean over members of their mean
  deltas (what the metrics report and what `propagation="expectation"` plans with).
- `rollout_particles(..., particles=P, propagation="ts1"|"tsinf", rng=...)` gives P sampled
  futures (P, B, H, 6): each particle is one world, one member for every row of the batch (the
  B candidates of the CAV or the M HDVs, so that candidates are compared on the same models),
  re-drawn every step (`ts1`) or kept for the horizon (`tsinf`); probabilistic members add their
  Gaussian noise (drawn per row, in the normalised delta space). Every draw comes from `rng`:
  the same seed gives the same futures.
- `predictive(states, controls)`: the ensemble's moment-matched Gaussian (mean, variance) of the
  normalised delta: the members' aleatoric variance averaged plus the spread of their means
  (only the spread for deterministic members), for the calibration metrics.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pipeline import components
from pipeline.errors import ConfigError
from pipeline.predictors.predictor import N_STATE, Predictor, numpy_layers, run_layers

PROPAGATIONS = ("expectation", "ts1", "tsinf")
MAX_LOGVAR_INIT = 0.5  # mbrl-lib's GaussianMLP initial bounds on the log-variance
MIN_LOGVAR_INIT = -10.0
LOGVAR_BOUND_WEIGHT = 0.01  # the NLL's penalty on (max_logvar - min_logvar), as mbrl-lib

MemberStep = Callable[[np.ndarray, "np.ndarray | None"], "tuple[np.ndarray, np.ndarray | None]"]


def soft_clamp(raw, lo, hi, softplus=F.softplus):
    """Bounded log-variance: smoothly below `hi`, then above `lo` (torch or numpy)."""
    logvar = hi - softplus(hi - raw)
    return lo + softplus(logvar - lo)


def _np_softplus(x: np.ndarray) -> np.ndarray:
    return np.logaddexp(0.0, x)


class GaussianHead(nn.Module):
    """A trunk with 12 outputs as (mean (B, 6), log-variance (B, 6)) of the normalised delta."""

    def __init__(self, trunk: nn.Module):
        super().__init__()
        self.trunk = trunk
        self.max_logvar = nn.Parameter(torch.full((N_STATE,), MAX_LOGVAR_INIT))
        self.min_logvar = nn.Parameter(torch.full((N_STATE,), MIN_LOGVAR_INIT))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.trunk(x)
        return out[:, :N_STATE], soft_clamp(out[:, N_STATE:], self.min_logvar, self.max_logvar)


class Ensemble(nn.Module):
    """E members; `forward` is the expectation (B, w, F) -> (B, 6), the mean of their means."""

    def __init__(self, members: list[nn.Module], probabilistic: bool):
        super().__init__()
        self.members = nn.ModuleList(members)
        self.probabilistic = probabilistic

    def member(self, m: int, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Member m's (mean (B, 6), log-variance (B, 6) or None)."""
        out = self.members[m](x)
        return out if self.probabilistic else (out, None)

    def members_forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(means (E, B, 6), log-variances (E, B, 6) or None)."""
        outs = [self.member(m, x) for m in range(len(self.members))]
        means = torch.stack([mean for mean, _ in outs])
        return means, torch.stack([lv for _, lv in outs]) if self.probabilistic else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.members_forward(x)[0].mean(0)


class EnsembleStep:
    """The planner's hot-loop functions of an ensemble (built once per planner, like
    `Predictor.stepper`). Calling it is the expectation step, (B, w, 6) states [, (B, w, 3)
    commands] -> (B, 6) next states; `members[m]` gives member m's normalised (mean (B, 6),
    std (B, 6) or None); `next_states(states, z)` turns normalised deltas into next states."""

    def __init__(self, members: list[MemberStep], next_states: Callable[[np.ndarray, np.ndarray], np.ndarray]):
        self.members, self.next_states = members, next_states

    def __call__(self, states: np.ndarray, controls: np.ndarray | None = None) -> np.ndarray:
        means = [step(states, controls)[0] for step in self.members]
        return self.next_states(states, np.mean(means, axis=0))


class EnsemblePredictor(Predictor):
    """`members` networks of the `net` node (probabilistic: Gaussian heads) behind one
    normalisation. Saved and loaded like any predictor (`pipeline.predictors.artifact`)."""

    def __init__(self, kind: str, agent: str, window: int, net: dict, members: int = 5, probabilistic: bool = False):
        if not members >= 1:
            raise ValueError(f"an ensemble needs members >= 1, got {members}")
        self.members, self.probabilistic = int(members), bool(probabilistic)
        super().__init__(kind, agent, window, net)

    @property
    def spec(self) -> dict:
        """What an artifact records beside `net` to rebuild the ensemble."""
        return {"members": self.members, "probabilistic": self.probabilistic}

    def _make_net(self) -> nn.Module:
        if self.probabilistic and not components.wants(self.net_config, "out_features"):
            raise ConfigError(f"predictor.probabilistic: {self.net_config.get(components.TARGET)} takes no `out_features` argument")
        if self.probabilistic:
            return Ensemble([GaussianHead(self.build_net(2 * N_STATE)) for _ in range(self.members)], True)
        return Ensemble([self.build_net() for _ in range(self.members)], False)

    # --- distributions ---------------------------------------------------------------------
    @torch.inference_mode()
    def predictive(self, states: np.ndarray, controls: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The moment-matched Gaussian of the normalised next-state delta: (mean (B, 6),
        variance (B, 6)) = (mean of the members' means, mean of their variances + variance of
        their means)."""
        self._check_inputs(states, controls)
        c = None if controls is None else torch.as_tensor(controls, dtype=torch.float64)
        x = self.normalised_inputs(torch.as_tensor(states, dtype=torch.float64), c)
        means, logvars = self.net.members_forward(x)
        means = means.double()
        var = means.var(0, unbiased=False)
        if logvars is not None:
            var = var + logvars.double().exp().mean(0)
        return means.mean(0).numpy(), var.numpy()

    # --- the planner's hot loop ---------------------------------------------------------------
    @torch.inference_mode()
    def stepper(self) -> EnsembleStep:
        """Member steps as numpy matrix products for `LINEAR_CHAIN` networks (float64), through
        torch otherwise; calling the result is the expectation step."""
        inputs, next_states = self.numpy_normalisation()
        return EnsembleStep([self._member_step(m, inputs) for m in range(self.members)], next_states)

    def _member_step(self, m: int, inputs) -> MemberStep:
        member = self.net.members[m]
        layers = numpy_layers(member.trunk if self.probabilistic else member)
        if layers is None:
            return self._torch_member_step(m)
        if not self.probabilistic:
            return lambda states, controls=None: (run_layers(layers, inputs(states, controls)), None)
        lo, hi = (b.detach().double().numpy().copy() for b in (member.min_logvar, member.max_logvar))

        def step(states: np.ndarray, controls: np.ndarray | None = None):
            z = run_layers(layers, inputs(states, controls))
            return z[:, :N_STATE], np.exp(0.5 * soft_clamp(z[:, N_STATE:], lo, hi, softplus=_np_softplus))

        return step

    def _torch_member_step(self, m: int) -> MemberStep:
        def step(states: np.ndarray, controls: np.ndarray | None = None):
            with torch.inference_mode():
                c = None if controls is None else torch.as_tensor(controls, dtype=torch.float64)
                mean, logvar = self.net.member(m, self.normalised_inputs(torch.as_tensor(states, dtype=torch.float64), c))
            return mean.double().numpy(), None if logvar is None else (0.5 * logvar.double()).exp().numpy()

        return step

    def draws(self, propagation: str) -> bool:
        """Sampled particles (`ts1`, `tsinf`) draw their members (and Gaussian noise); the
        expectation draws nothing."""
        return propagation != "expectation"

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
        """`rollout` with a particle axis first: (P', B, H, 6); P' = 1 for `expectation` (the
        mean over members at every step), P' = `particles` for `ts1` / `tsinf`. Arguments as
        `Predictor.rollout`; `step` a ready `stepper()` (built here if None)."""
        if propagation not in PROPAGATIONS:
            raise ValueError(f"propagation: must be one of {PROPAGATIONS}, got {propagation!r}")
        step = step if isinstance(step, EnsembleStep) else self.stepper()
        if not self.draws(propagation):  # the expectation: the mean over members at every step
            return self.rollout(states, past_controls, future_controls, horizon, step=step)[None]
        if rng is None:
            raise ValueError(f"propagation={propagation!r} samples members: it needs an rng (np.random.Generator)")
        if not particles >= 1:
            raise ValueError(f"particles: must be >= 1, got {particles}")
        b = len(states)

        def tile(a: np.ndarray | None) -> np.ndarray | None:  # (B, ...) -> (P * B, ...), particle-major
            return None if a is None else np.tile(np.asarray(a, dtype=np.float64), (particles,) + (1,) * (np.ndim(a) - 1))

        assigned: list[np.ndarray] = []
        sample = self._sampling_step(step, particles, b, propagation, rng, assigned)
        out = self.rollout(tile(states), tile(past_controls), tile(future_controls), horizon, step=sample)
        self.last_assignment = np.stack(assigned, axis=1)  # (P, H): the member of each particle at each step
        return out.reshape(particles, b, *out.shape[1:])

    def _sampling_step(self, step: EnsembleStep, particles: int, b: int, propagation: str, rng: np.random.Generator, assigned: list):
        """A one-step function over (P * B) rows that picks each particle's member (re-drawn at
        every call for ts1, drawn once for tsinf; appended to `assigned`) and samples its Gaussian."""
        kept = rng.integers(0, self.members, size=particles)

        def sample(states: np.ndarray, controls: np.ndarray | None = None) -> np.ndarray:
            chosen = rng.integers(0, self.members, size=particles) if propagation == "ts1" else kept
            assigned.append(chosen)
            rows = np.repeat(chosen, b)
            eps = rng.standard_normal((len(states), N_STATE)) if self.probabilistic else None
            z = np.empty((len(states), N_STATE))
            for m in np.unique(chosen):
                sel = rows == m
                mean, std = step.members[m](states[sel], None if controls is None else controls[sel])
                z[sel] = mean if std is None else mean + std * eps[sel]
            return step.next_states(states, z)

        return sample


def new_predictor(p, agent: str, window: int) -> Predictor:
    """A fresh, untrained predictor of the `predictor` config `p` (`PredictorConfig`): an
    ensemble when it names a `base`, else the plain network."""
    if p.base is None:
        return Predictor(p.kind, agent, window, p.net)
    return EnsemblePredictor(p.kind, agent, window, p.net, members=p.members, probabilistic=p.probabilistic)
