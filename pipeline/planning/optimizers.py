"""Trajectory optimizers over discrete action sequences. One contract (mbrl-lib's
`TrajectoryOptimizer`): `optimize(obj_fun, x0=None) -> plan` and `reset()` per episode.

`obj_fun` maps a batch of action sequences (B, H) ints in [0, 9) to costs (B,); the
optimizer returns the best sequence found (H,). `x0` (H,), when given, is a warm start: the
previous decision's plan shifted by one step (see `MPCAgent`); both optimizers here score it
beside their samples, so the result is never worse, under the model, than carrying on with
the previous plan. They know nothing about vehicles.

Each is built from `conf/planner/optimizer/<name>.yaml` (`pipeline.components`); a new one is
a class with this contract plus one YAML file (`pipeline/planning/icem.py` and `mppi.py` were
added that way). The helpers here (categorical sampling with temporal correlation, weighted
frequencies, shifting a plan's distributions) are shared by them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pipeline.planning.checks import FRACTION_BELOW_ONE, POSITIVE, require
from pipeline.sim.actions import N_ACTIONS

ObjFun = Callable[[np.ndarray], np.ndarray]


def constant_sequences(horizon: int) -> np.ndarray:
    """(9, H): each action held for the whole horizon."""
    return np.repeat(np.arange(N_ACTIONS)[:, None], horizon, axis=1)


def sample_sequences(probs: np.ndarray, n: int, rng: np.random.Generator, correlation: float = 0.0) -> np.ndarray:
    """(n, H) action sequences drawn from per-step categorical distributions `probs` (H, 9).

    `correlation` in [0, 1) is the discrete counterpart of iCEM's coloured noise: each step
    repeats the previous step's action with this probability (else it is drawn from its own
    distribution), so sequences hold actions for stretches, as an escape swerve does."""
    cdf = probs.cumsum(axis=1)  # (H, 9)
    u = rng.random((n, len(probs), 1))
    draws = np.minimum((u > cdf[None]).sum(axis=2), N_ACTIONS - 1)
    if correlation > 0:
        stick = rng.random((n, len(probs))) < correlation
        for t in range(1, len(probs)):
            draws[:, t] = np.where(stick[:, t], draws[:, t - 1], draws[:, t])
    return draws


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


class RandomShooting:
    """The paper's planner: sample `n` uniformly random sequences, keep the cheapest.

    `constant_candidates=True` also evaluates the 9 sequences that hold one action for the
    whole horizon (uniform sampling almost never proposes a sustained swerve)."""

    def __init__(self, n: int, horizon: int, constant_candidates: bool, rng: np.random.Generator):
        self.check_params({"n": n, "horizon": horizon})
        self.n, self.horizon, self.rng, self.constant_candidates = n, horizon, rng, constant_candidates

    @staticmethod
    def check_params(params: dict) -> None:
        require(params, POSITIVE, "n", "horizon")

    def reset(self) -> None:
        """Nothing carries over between episodes."""

    def optimize(self, obj_fun: ObjFun, x0: np.ndarray | None = None) -> np.ndarray:
        actions = self.rng.integers(N_ACTIONS, size=(self.n, self.horizon))
        actions = with_extras(actions, self.horizon, self.constant_candidates, x0)
        return actions[int(np.argmin(obj_fun(actions)))]


class CEM:
    """Cross-entropy method on per-step categorical distributions over the 9 actions.

    Each iteration samples `n` sequences, refits the distributions to the `n // 3` cheapest
    (smoothed with weight `alpha` on the old ones) and keeps the best sequence seen. The
    constant candidates and the warm start are scored in the first iteration.
    """

    def __init__(self, n: int, horizon: int, iterations: int, alpha: float, constant_candidates: bool, rng: np.random.Generator):
        self.check_params({"n": n, "horizon": horizon, "iterations": iterations, "alpha": alpha})
        self.n, self.horizon, self.rng, self.iterations, self.alpha = n, horizon, rng, iterations, alpha
        self.n_elite = max(1, n // 3)
        self.constant_candidates = constant_candidates

    @staticmethod
    def check_params(params: dict) -> None:
        require(params, POSITIVE, "n", "horizon", "iterations")
        require(params, FRACTION_BELOW_ONE, "alpha")

    def reset(self) -> None:
        """Each decision starts from uniform distributions: nothing carries over."""

    def _sample(self, probs: np.ndarray) -> np.ndarray:
        return sample_sequences(probs, self.n, self.rng)

    def optimize(self, obj_fun: ObjFun, x0: np.ndarray | None = None) -> np.ndarray:
        probs = np.full((self.horizon, N_ACTIONS), 1.0 / N_ACTIONS)
        best, best_cost = None, np.inf
        for it in range(self.iterations):
            actions = self._sample(probs)
            if it == 0:
                actions = with_extras(actions, self.horizon, self.constant_candidates, x0)
            costs = obj_fun(actions)
            order = np.argsort(costs, kind="stable")
            if costs[order[0]] < best_cost:
                best, best_cost = actions[order[0]], float(costs[order[0]])
            elite = actions[order[: self.n_elite]]
            freq = np.stack([np.bincount(elite[:, t], minlength=N_ACTIONS) for t in range(self.horizon)]) / len(elite)
            probs = self.alpha * probs + (1 - self.alpha) * freq
        return best
