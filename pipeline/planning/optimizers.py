"""Trajectory optimizers over discrete action sequences. One contract: `optimize(obj_fun)`.

`obj_fun` maps a batch of action sequences (B, H) ints in [0, 9) to costs (B,); the
optimizer returns the best sequence found (H,). It knows nothing about vehicles.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pipeline.sim.actions import N_ACTIONS

ObjFun = Callable[[np.ndarray], np.ndarray]


def constant_sequences(horizon: int) -> np.ndarray:
    """(9, H): each action held for the whole horizon."""
    return np.repeat(np.arange(N_ACTIONS)[:, None], horizon, axis=1)


class RandomShooting:
    """The paper's planner: sample `n` uniformly random sequences, keep the cheapest.

    `constant_candidates=True` also evaluates the 9 sequences that hold one action for the
    whole horizon (uniform sampling almost never proposes a sustained swerve)."""

    def __init__(self, n: int, horizon: int, rng: np.random.Generator, constant_candidates: bool = False):
        self.n, self.horizon, self.rng, self.constant_candidates = n, horizon, rng, constant_candidates

    def optimize(self, obj_fun: ObjFun) -> np.ndarray:
        actions = self.rng.integers(N_ACTIONS, size=(self.n, self.horizon))
        if self.constant_candidates:
            actions = np.concatenate([actions, constant_sequences(self.horizon)])
        return actions[int(np.argmin(obj_fun(actions)))]


class CEM:
    """Cross-entropy method on per-step categorical distributions over the 9 actions.

    Each iteration samples `n` sequences, refits the distributions to the `n // 3` cheapest
    (smoothed with weight `alpha` on the old ones) and keeps the best sequence seen.
    """

    def __init__(
        self,
        n: int,
        horizon: int,
        rng: np.random.Generator,
        iterations: int = 3,
        alpha: float = 0.1,
        constant_candidates: bool = False,
    ):
        self.n, self.horizon, self.rng, self.iterations, self.alpha = n, horizon, rng, iterations, alpha
        self.n_elite = max(1, n // 3)
        self.constant_candidates = constant_candidates

    def _sample(self, probs: np.ndarray) -> np.ndarray:
        cdf = probs.cumsum(axis=1)  # (H, 9)
        u = self.rng.random((self.n, self.horizon, 1))
        return np.minimum((u > cdf[None]).sum(axis=2), N_ACTIONS - 1)

    def optimize(self, obj_fun: ObjFun) -> np.ndarray:
        probs = np.full((self.horizon, N_ACTIONS), 1.0 / N_ACTIONS)
        best, best_cost = None, np.inf
        for it in range(self.iterations):
            actions = self._sample(probs)
            if self.constant_candidates and it == 0:
                actions = np.concatenate([actions, constant_sequences(self.horizon)])
            costs = obj_fun(actions)
            order = np.argsort(costs, kind="stable")
            if costs[order[0]] < best_cost:
                best, best_cost = actions[order[0]], float(costs[order[0]])
            elite = actions[order[: self.n_elite]]
            freq = np.stack([np.bincount(elite[:, t], minlength=N_ACTIONS) for t in range(self.horizon)]) / len(elite)
            probs = self.alpha * probs + (1 - self.alpha) * freq
        return best


OPTIMIZERS = {"random_shooting": RandomShooting, "cem": CEM}
