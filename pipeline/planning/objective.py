"""The MPC objective: a weighted sum of named cost terms over a rollout (`planner.cost`).

    cost(plan) = aggregate over particles of
                 sum_k discount^k sum_{discounted terms t} w_t c_t[k]  +  sum_k sum_{other terms t} w_t c_t[k]

A term (`pipeline.planning.terms`) sees one batch of predicted futures as a `Predicted`: the
states (P, B, H, V, 6) with named features, the action sequences (B, H), the commands they give
(B, H, 3) and the scene (road edges, the scenario's constants such as mu); it returns per-step
costs (P, B, H). Its weight is its `weight` argument (`planner.cost.terms.<name>.weight`). What
every term shares is applied here, once: the keep/keep tail after the plan (`tail_steps`), the
mask of steps that count (after a true-simulator crash nothing does), the discount, and the
aggregation over particles (`risk`: `mean`, `max`, or `cvar` = the mean of the worst `risk_alpha`
share). A term with `discounted = False` (a crash costs the same whenever it comes) is summed
undiscounted. This is mbrl-lib's `reward_fn(actions, next_obs)` with HighwayEnv's named terms.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Annotated, ClassVar

import numpy as np

from pipeline.checks import FRACTION_ABOVE_ZERO, NonNegativeInt, checked, one_of
from pipeline.errors import NonFiniteError
from pipeline.sim.actions import KEEP, action_controls
from pipeline.sim.features import STATE_FEATURES

ObjFun = Callable[[np.ndarray], np.ndarray]
RISKS = ("mean", "max", "cvar")


@dataclass
class Predicted:
    """What a cost term sees: one batch of candidate plans and their predicted futures.

    states (P, B, H, V, 6) in `STATE_FEATURES` order (the CAV in vehicle row 0, then any number of
    HDVs); actions (B, H) (the plan and its tail); crashed (P, B, H): the steps at and after a
    collision that the dynamics itself reported (the true simulator's); scene: the decision's
    `pipeline.planning.dynamics.Scene`."""

    states: np.ndarray
    actions: np.ndarray
    crashed: np.ndarray
    scene: object
    given_controls: np.ndarray | None = None

    @functools.cached_property
    def controls(self) -> np.ndarray:
        """(B, H, 3) the commands (throttle, wheel, brake) after each action."""
        if self.given_controls is not None:
            return self.given_controls
        return action_controls(self.actions, self.scene.wheel, self.scene.scenario)

    def feature(self, name: str, vehicle: int | slice = slice(None)) -> np.ndarray:
        """One state feature (`x`, `y`, `vx`, `vy`, `ax`, `ay`) of `vehicle` (0: the CAV), (P, B, H[, V])."""
        return self.states[..., vehicle, STATE_FEATURES.index(name)]


class CostTerm:
    """A named part of the objective: `__call__(predicted) -> (P, B, H)` per-step costs, scaled by
    `weight`. Subclasses take `weight` and their own keys as constructor arguments (their config
    node's keys, range-checked from their annotations). `nonnegative`: the term's costs are never
    below 0 and its weight may not be negative (it is only declared where both hold)."""

    discounted: ClassVar[bool] = True
    nonnegative: ClassVar[bool] = False
    weight: float

    def __call__(self, predicted: Predicted) -> np.ndarray:
        raise NotImplementedError


def with_tail(actions: np.ndarray, tail_steps: int) -> np.ndarray:
    """(B, H) -> (B, H + tail): the plan followed by keep/keep (pedals off, wheel held)."""
    if tail_steps == 0:
        return actions
    return np.concatenate([actions, np.full((len(actions), tail_steps), KEEP, dtype=actions.dtype)], axis=1)


def aggregate(costs: np.ndarray, risk: str, alpha: float) -> np.ndarray:
    """(P, B) particle costs -> (B,): `mean`, `max`, or `cvar` = the mean of the ceil(alpha P)
    costliest particles (alpha = 1: the mean; alpha -> 0: the max)."""
    if risk == "mean" or len(costs) == 1:
        return costs.mean(axis=0)
    if risk == "max":
        return costs.max(axis=0)
    worst = int(np.ceil(alpha * len(costs)))
    return np.sort(costs, axis=0)[-worst:].mean(axis=0)


def finite_costs(costs: np.ndarray) -> np.ndarray:
    """`costs` (B,), refused if one is NaN or infinite: every term is finite on finite states, so
    one means a broken term or terminal value, which no search can rank."""
    if not np.all(np.isfinite(costs)):
        bad = int(np.count_nonzero(~np.isfinite(costs)))
        raise NonFiniteError(f"the planner's cost is NaN or infinite for {bad} of {len(costs)} candidate plans: check the "
                             "predictor pair (predictor.artifact or predictor.source) and a terminal value (value.artifact) if one is used")  # fmt: skip
    return costs


@checked
class Objective:
    """The planner's cost (`planner.cost`): named `terms`, discounted by `discount` per step, over
    the plan plus `tail_steps` of keep/keep, aggregated over particles by `risk`."""

    def __init__(
        self,
        terms: Mapping[str, CostTerm],
        discount: Annotated[float, FRACTION_ABOVE_ZERO],
        tail_steps: NonNegativeInt,
        risk: Annotated[str, one_of(*RISKS)],
        risk_alpha: Annotated[float, FRACTION_ABOVE_ZERO],
    ):
        self.terms = dict(terms)
        self.discount, self.tail_steps, self.risk, self.risk_alpha = discount, tail_steps, risk, risk_alpha

    @property
    def floor(self) -> float:
        """The least cost any plan can have: 0 when every term is `nonnegative` (a weighted,
        discounted sum and an aggregate of non-negative numbers), else -inf."""
        return 0.0 if all(term.nonnegative for term in self.terms.values()) else -np.inf

    def of(self, dynamics, scene, terminal=None) -> ObjFun:
        """(B, H) action sequences -> (B,) costs, through `dynamics` (prepared on `scene`).
        `terminal` (`pipeline.value.terminal.TerminalValue`, or None): a cost of each particle's
        end state, weighted by its `weight` and discounted to the end of the rollout.

        The function's `floor` tells a search when nothing it has not scored can beat what it
        has: no plan costs less, and a call has no effect but its costs (the dynamics draw
        nothing from the random stream: `dynamics.draws` is False). Otherwise it is -inf: with a
        terminal value (a network's output has no bound) or dynamics that sample, every call counts."""

        def obj_fun(actions: np.ndarray) -> np.ndarray:
            actions = with_tail(actions, self.tail_steps)
            out = dynamics.rollout(actions)  # states (P, B, H', V, 6)
            if not np.isfinite(out.states).all():  # NaN positions would make every TTC term 0: refused, never ranked
                raise NonFiniteError("the predicted states are not finite (NaN or infinite) for some candidate plans: check "
                                     "the predictor pair (predictor.artifact or predictor.source)")  # fmt: skip
            predicted = Predicted(out.states, actions, out.crashed, scene, out.controls)
            costs = self.particle_costs(predicted, out.valid)
            if terminal is not None:
                end = self.discount ** actions.shape[1] * terminal.weight * terminal(predicted)
                costs = costs + np.where(out.valid[..., -1], end, 0.0)  # after a true crash: its own cost only
            return finite_costs(aggregate(costs, self.risk, self.risk_alpha))

        obj_fun.floor = self.floor if terminal is None and getattr(dynamics, "draws", True) is False else -np.inf
        return obj_fun

    def particle_costs(self, predicted: Predicted, valid: np.ndarray) -> np.ndarray:
        """(P, B) the cost of each particle's future: discounted terms over the steps that count
        (`valid` (P, B, H)), then the undiscounted ones."""
        steps = None
        for term in self.terms.values():
            if term.discounted:
                part = term.weight * term(predicted)
                steps = part if steps is None else steps + part
        h = predicted.actions.shape[1]
        total = np.zeros(valid.shape[:2]) if steps is None else np.where(valid, steps, 0.0) @ (self.discount ** np.arange(h))
        for term in self.terms.values():
            if not term.discounted:
                total = total + (term.weight * term(predicted)).sum(axis=-1)
        return total
