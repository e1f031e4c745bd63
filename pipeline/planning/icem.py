"""iCEM (Pinneri et al. 2020, "Sample-efficient cross-entropy method for real-time planning")
for 9 discrete actions: CEM on per-step categorical distributions with iCEM's improvements.

- population decay: iteration i samples max(n / population_decay**i, 2 * elites) sequences;
- elites kept: a `keep_elites` share of each iteration's elites is scored again in the next
  iteration, and (shifted one step) in the first iteration of the next decision;
- temporally correlated sampling (`correlation`, see `optimizers.sample_sequences`), the
  discrete counterpart of coloured noise;
- the mode sequence of the final distributions is scored in the last iteration (iCEM adds
  the mean action);
- warm start: the distributions of the previous decision, shifted one step, start the next
  one; `reset()` forgets them (per episode). `x0`, when given, is scored too.
The best sequence scored is returned.
"""

from __future__ import annotations

import numpy as np

from pipeline.planning.checks import AT_LEAST_ONE, FRACTION_ABOVE_ZERO, FRACTION_BELOW_ONE, POSITIVE, require
from pipeline.planning.optimizers import ObjFun, with_extras, frequencies, sample_sequences, shifted
from pipeline.sim.actions import KEEP, N_ACTIONS


class ICEM:
    def __init__(
        self,
        n: int,
        horizon: int,
        iterations: int,
        elites: float,
        population_decay: float,
        keep_elites: float,
        correlation: float,
        alpha: float,
        constant_candidates: bool,
        rng: np.random.Generator,
    ):
        self.check_params(
            {"n": n, "horizon": horizon, "iterations": iterations, "elites": elites, "population_decay": population_decay,
             "keep_elites": keep_elites, "correlation": correlation, "alpha": alpha}  # fmt: skip
        )
        self.n, self.horizon, self.iterations, self.rng = n, horizon, iterations, rng
        self.n_elite = max(1, int(round(elites * n)))
        self.decay, self.keep, self.correlation, self.alpha = population_decay, keep_elites, correlation, alpha
        self.constant_candidates = constant_candidates
        self.reset()

    @staticmethod
    def check_params(params: dict) -> None:
        require(params, POSITIVE, "n", "horizon", "iterations")
        require(params, FRACTION_ABOVE_ZERO, "elites", "keep_elites")
        require(params, AT_LEAST_ONE, "population_decay")
        require(params, FRACTION_BELOW_ONE, "correlation", "alpha")

    def reset(self) -> None:
        self._probs: np.ndarray | None = None
        self._elites: np.ndarray | None = None

    def optimize(self, obj_fun: ObjFun, x0: np.ndarray | None = None) -> np.ndarray:
        h = self.horizon
        probs = shifted(self._probs) if self._probs is not None else np.full((h, N_ACTIONS), 1.0 / N_ACTIONS)
        carried = None
        if self._elites is not None:  # last decision's kept elites, one step on
            carried = np.concatenate([self._elites[:, 1:], np.full((len(self._elites), 1), KEEP)], axis=1)
        best, best_cost = None, np.inf
        for it in range(self.iterations):
            size = max(int(self.n / self.decay**it), 2 * self.n_elite)
            actions = sample_sequences(probs, size, self.rng, self.correlation)
            if it == 0:
                actions = with_extras(actions, h, self.constant_candidates, x0)
            if carried is not None:
                actions = np.concatenate([actions, carried])
            if it == self.iterations - 1:
                actions = np.concatenate([actions, probs.argmax(axis=1)[None]])
            costs = obj_fun(actions)
            order = np.argsort(costs, kind="stable")
            if costs[order[0]] < best_cost:
                best, best_cost = actions[order[0]].copy(), float(costs[order[0]])
            elite = actions[order[: self.n_elite]]
            probs = self.alpha * probs + (1 - self.alpha) * frequencies(elite)
            carried = elite[: max(1, int(round(self.keep * len(elite))))]
        self._probs, self._elites = probs, carried
        return best
