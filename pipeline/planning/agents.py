"""The policy interface and the MPC agent. One interface: `reset(env, obs)` at the start of an
episode, `act(env, obs) -> action` every step (`TimedPolicy` records each decision's wall time).

Every policy is built from the `planner` config node by `pipeline.components.build`: the node's
`_target_` names the class, its keys are the class's own arguments, and its nested nodes
(`dynamics`, `optimizer`, `cost` and the cost's `terms`) are components too (`conf/planner/`).
So swapping a planner, an optimizer, a dynamics backend or a cost term is a config change, and
a new one is a class plus a YAML file. The baselines are in `pipeline.planning.baselines` and
`pipeline.planning.human_reference`.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from pipeline import components
from pipeline.planning.dynamics import ObservationWindow, Scene
from pipeline.planning.objective import Objective


class TimedPolicy:
    """Records the wall time of every decision [ms]."""

    def __init__(self) -> None:
        self.decision_ms: list[float] = []

    def act(self, env, obs) -> int:
        start = time.perf_counter()
        action = self._act(env, obs)
        self.decision_ms.append(1e3 * (time.perf_counter() - start))
        return action

    def reset(self, env, obs) -> None:
        pass


class MPCAgent(TimedPolicy):
    """Model predictive control: each step, optimise an H-step action sequence through the
    dynamics backend under the objective and execute its first action (then replan).

    `dynamics` (`pipeline.planning.dynamics`) rolls candidate plans out, `optimizer`
    (`pipeline.planning.optimizers`) searches them, `cost` (`pipeline.planning.objective.Objective`)
    scores them; `window` observations are kept per vehicle for the predictors. The optimizer is
    `reset()` per episode: whatever it carries from one decision to the next (iCEM's and MPPI's
    distributions) is its own business. `terminal_value` (`pipeline.value.terminal`, or None) adds
    the learned value of each plan's end state to its cost."""

    def __init__(self, dynamics, optimizer, cost: Objective, window: int, terminal_value=None):
        super().__init__()
        self.dynamics, self.optimizer, self.cost, self.terminal_value = dynamics, optimizer, cost, terminal_value
        self.history = ObservationWindow(window)
        self.model_evaluations: list[int] = []  # per decision: network evaluations x sequences x steps

    def reset(self, env, obs) -> None:
        self.history.reset(obs, getattr(env, "observed_ids", None))
        self._first = True
        self.optimizer.reset()

    def _act(self, env, obs) -> int:
        if not self._first:
            self.history.push(obs, getattr(env, "observed_ids", None))
        self._first = False
        scene = Scene.observe(env, self.history.array())
        self.dynamics.prepare(scene)
        terminal = {} if self.terminal_value is None else {"terminal": self.terminal_value}
        plan = np.asarray(self.optimizer.optimize(self.cost.of(self.dynamics, scene, **terminal)))
        self.model_evaluations.append(self.dynamics.evaluations)
        return int(plan[0])


def build_planner(planner: dict, *, rng: np.random.Generator, window: int, scenario, load_models: Callable):
    """The policy of a validated `planner` node (its `name` is for tracking only). The
    predictors are loaded, by `load_models() -> (f_cav, f_hdv)`, only if a component asks."""
    pair: list = []

    def model(i: int):
        if not pair:
            pair.extend(load_models())
        return pair[i]

    provide = {"rng": lambda: rng, "window": lambda: window, "scenario": lambda: scenario, "f_cav": lambda: model(0), "f_hdv": lambda: model(1)}
    return components.build(without_name(planner), "planner", provide)


def without_name(planner: dict) -> dict:
    return {k: v for k, v in planner.items() if k != "name"}


def needs_models(planner: dict) -> bool:
    """Whether this planner drives with the learned predictors (else none are loaded)."""
    return components.wants(without_name(planner), "f_cav")
