"""MPPI (model predictive path integral control) for 9 discrete actions.

Each iteration samples `n` sequences from per-step categorical distributions (temporally
correlated, see `optimizers.sample_sequences`), weights them by exp(-(cost - min) / (T s)),
with T the `temperature` and s the batch's cost standard deviation (costs here span orders of
magnitude, from a TTC term of 0.1 to a crash's 1e6), and moves each step's distribution to the
weighted action frequencies (smoothed by `alpha`). The mode sequence of the final distributions
is scored too; the best sequence scored is returned. Warm start: the previous decision's
distributions shifted one step; `reset()` forgets them. `x0`, when given, is scored too.
"""

from __future__ import annotations

import numpy as np

from pipeline.planning.checks import FRACTION_BELOW_ONE, POSITIVE, require
from pipeline.planning.optimizers import ObjFun, with_extras, frequencies, sample_sequences, shifted
from pipeline.sim.actions import N_ACTIONS


class MPPI:
    def __init__(
        self,
        n: int,
        horizon: int,
        iterations: int,
        temperature: float,
        correlation: float,
        alpha: float,
        constant_candidates: bool,
        rng: np.random.Generator,
    ):
        self.check_params(
            {"n": n, "horizon": horizon, "iterations": iterations, "temperature": temperature,
             "correlation": correlation, "alpha": alpha}  # fmt: skip
        )
        self.n, self.horizon, self.iterations, self.rng = n, horizon, iterations, rng
        self.temperature, self.correlation, self.alpha = temperature, correlation, alpha
        self.constant_candidates = constant_candidates
        self.reset()

    @staticmethod
    def check_params(params: dict) -> None:
        require(params, POSITIVE, "n", "horizon", "iterations", "temperature")
        require(params, FRACTION_BELOW_ONE, "correlation", "alpha")

    def reset(self) -> None:
        self._probs: np.ndarray | None = None

    def weights(self, costs: np.ndarray) -> np.ndarray:
        """(B,) softmax weights of the costs at this temperature."""
        spread = float(np.std(costs))
        z = (costs - costs.min()) / (self.temperature * spread) if spread > 0 else np.zeros_like(costs)
        w = np.exp(-z)
        return w / w.sum()

    def optimize(self, obj_fun: ObjFun, x0: np.ndarray | None = None) -> np.ndarray:
        h = self.horizon
        probs = shifted(self._probs) if self._probs is not None else np.full((h, N_ACTIONS), 1.0 / N_ACTIONS)
        best, best_cost = None, np.inf
        for it in range(self.iterations):
            actions = sample_sequences(probs, self.n, self.rng, self.correlation)
            if it == 0:
                actions = with_extras(actions, h, self.constant_candidates, x0)
            if it == self.iterations - 1:
                actions = np.concatenate([actions, probs.argmax(axis=1)[None]])
            costs = obj_fun(actions)
            i = int(np.argmin(costs))
            if costs[i] < best_cost:
                best, best_cost = actions[i].copy(), float(costs[i])
            probs = self.alpha * probs + (1 - self.alpha) * frequencies(actions, self.weights(costs))
        self._probs = probs
        return best
