"""Trajectory optimizers over discrete action sequences. One contract (mbrl-lib's
`TrajectoryOptimizer`): `optimize(obj_fun, x0=None) -> plan` and `reset()` per episode.

`obj_fun` maps a batch of action sequences (B, H) ints in [0, 9) to costs (B,); the
optimizer returns the best sequence found (H,). `x0` (H,), when a caller gives one, is an
initial guess, scored beside the samples (the result is never worse than it under the model).
What an optimizer carries from one decision to the next is its own state (iCEM's and MPPI's
warm-started distributions), forgotten at `reset()`. Optimizers know nothing about vehicles.

Each is built from `conf/planner/optimizer/<name>.yaml` (`pipeline.components`); a new one is
a class with this contract plus one YAML file (`pipeline/planning/icem.py` and `mppi.py` are
such classes). The helpers here (categorical sampling, weighted frequencies, shifting a plan's
distributions) are shared by them.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np

from pipeline.checks import FRACTION_BELOW_ONE, PositiveInt, checked
from pipeline.planning.objective import ObjFun
from pipeline.sim.actions import N_ACTIONS

__all__ = ["CEM", "ObjFun", "RandomShooting", "constant_sequences", "frequencies", "sample_sequences", "shifted", "with_extras"]


def constant_sequences(horizon: int) -> np.ndarray:
    """(9, H): each action held for the whole horizon."""
    return np.repeat(np.arange(N_ACTIONS)[:, None], horizon, axis=1)


def sample_sequences(probs: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, H) action sequences drawn from per-step categorical distributions `probs` (H, 9)."""
    cdf = probs.cumsum(axis=1)  # (H, 9)
    u = rng.random((n, len(probs), 1))
    return np.minimum((u > cdf[None]).sum(axis=2), N_ACTIONS - 1)


def frequencies(sequences: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """(H, 9): per step, the (weighted) share of each action among `sequences` (B, H)."""
    weights = np.full(len(sequences), 1.0 / len(sequences)) if weights is None else weights
    out = np.zeros((sequences.shape[1], N_ACTIONS))
    for t in range(sequences.shape[1]):
        np.add.at(out[t], sequences[:, t], weights)
    return out


def shifted(probs: np.ndarray) -> np.ndarray:
    """Per-step distributions moved one step on (the first dropped, a uniform one appended)."""
    return np.concatenate([probs[1:], np.full((1, N_ACTIONS), 1.0 / N_ACTIONS)])


def with_extras(actions: np.ndarray, horizon: int, constant: bool, x0: np.ndarray | None) -> np.ndarray:
    """Samples (B, H), then the 9 hold-one-action sequences, then the warm start."""
    parts = [actions]
    if constant:
        parts.append(constant_sequences(horizon))
    if x0 is not None:
        parts.append(np.asarray(x0, dtype=actions.dtype).reshape(1, horizon))
    return np.concatenate(parts) if len(parts) > 1 else actions


@checked
class RandomShooting:
    """The paper's planner: sample `n` uniformly random sequences, keep the cheapest.

    `constant_candidates=True` also evaluates the 9 sequences that hold one action for the
    whole horizon (uniform sampling almost never proposes a sustained swerve)."""

    def __init__(self, n: PositiveInt, horizon: PositiveInt, constant_candidates: bool, rng: np.random.Generator):
        self.n, self.horizon, self.rng, self.constant_candidates = n, horizon, rng, constant_candidates

    def reset(self) -> None:
        """Nothing carries over between episodes."""

    def optimize(self, obj_fun: ObjFun, x0: np.ndarray | None = None) -> np.ndarray:
        actions = self.rng.integers(N_ACTIONS, size=(self.n, self.horizon))
        actions = with_extras(actions, self.horizon, self.constant_candidates, x0)
        return actions[int(np.argmin(obj_fun(actions)))]


@checked
class CEM:
    """Cross-entropy method on per-step categorical distributions over the 9 actions.

    Each iteration samples `n` sequences, refits the distributions to the `n // 3` cheapest
    (smoothed with weight `alpha` on the old ones) and keeps the best sequence seen. The
    constant candidates and the warm start are scored in the first iteration.

    Once the best sequence costs the objective's `floor` (`Objective.of`: 0 for the default
    cost, when no candidate sees a threat), no later sample can replace it, so the remaining
    iterations draw their samples (the random stream stays the same) without scoring them:
    the plan is the one the full search returns, from the first iteration's evaluations alone.
    """

    def __init__(
        self,
        n: PositiveInt,
        horizon: PositiveInt,
        iterations: PositiveInt,
        alpha: Annotated[float, FRACTION_BELOW_ONE],
        constant_candidates: bool,
        rng: np.random.Generator,
    ):
        self.n, self.horizon, self.rng, self.iterations, self.alpha = n, horizon, rng, iterations, alpha
        self.n_elite = max(1, n // 3)
        self.constant_candidates = constant_candidates

    def reset(self) -> None:
        """Each decision starts from uniform distributions: nothing carries over."""

    def _sample(self, probs: np.ndarray) -> np.ndarray:
        return sample_sequences(probs, self.n, self.rng)

    def optimize(self, obj_fun: ObjFun, x0: np.ndarray | None = None) -> np.ndarray:
        probs = np.full((self.horizon, N_ACTIONS), 1.0 / N_ACTIONS)
        best, best_cost = None, np.inf
        floor = getattr(obj_fun, "floor", -np.inf)
        for it in range(self.iterations):
            actions = self._sample(probs)
            if it == 0:
                actions = with_extras(actions, self.horizon, self.constant_candidates, x0)
            if best_cost <= floor:  # only a cheaper sequence replaces the best, and none is
                continue
            costs = obj_fun(actions)
            order = np.argsort(costs, kind="stable")
            if costs[order[0]] < best_cost:
                best, best_cost = actions[order[0]], float(costs[order[0]])
            elite = actions[order[: self.n_elite]]
            freq = np.stack([np.bincount(elite[:, t], minlength=N_ACTIONS) for t in range(self.horizon)]) / len(elite)
            probs = self.alpha * probs + (1 - self.alpha) * freq
        return best
