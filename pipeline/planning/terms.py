"""The cost terms of the MPC objective (`planner.cost.terms.<name>`, `pipeline.planning.objective`).

Each maps a batch of predicted futures (`Predicted`) to per-step costs (P, B, H):

- `VehicleTTC`: eq. 4, sum over the HDVs of 1 / TTC to the CAV (`pipeline.planning.cost.TTCCost`);
- `EdgeTTC`: eq. 5, sum over the two road edges of 1 / TTC with the CAV's own velocity; its
  weight is eq. 6's lambda;
- `Crash`: 1 at and after a collision (the dynamics' own, and with `predicted` the predicted
  states' overlaps and road-edge contacts, `pipeline.planning.collision`); not discounted;
- `Envelope`: the m/s^2 by which the commands ask the tyres for more than `margin` x mu g
  (`pipeline.planning.envelope`): the stable handling envelope.

A new term is a class like these (a `CostTerm` with a `weight` argument and its own keys) plus
its config node under `planner.cost.terms` (README, Extending).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, ClassVar

import numpy as np

from pipeline.checks import AT_LEAST_ONE, INTEGER, NonNegativeFloat, PositiveFloat, checked
from pipeline.planning.collision import predicted_crashes
from pipeline.planning.cost import TTCCost
from pipeline.planning.envelope import demand_excess
from pipeline.planning.objective import CostTerm, Predicted
from pipeline.sim.env import DT_S
from pipeline.sim.features import POSITION, VELOCITY


@checked
@dataclass(frozen=True)
class VehicleTTC(CostTerm):
    """Eq. 4: sum over HDVs of 1 / TTC_ij, each car covered by `circles` circles (1: the paper's
    single circle), TTC >= `t_safe_s` or receding costing nothing, `d_s_m` the safety distance."""

    weight: NonNegativeFloat
    t_safe_s: PositiveFloat = 5.0  # [s]
    d_s_m: NonNegativeFloat = 0.5  # [m] beyond the circles' radii
    circles: Annotated[int, AT_LEAST_ONE, INTEGER] = 3
    ttc: TTCCost = field(init=False, repr=False, compare=False)
    nonnegative: ClassVar[bool] = True  # 1 / TTC, TTC floored above 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "ttc", TTCCost(t_safe_s=self.t_safe_s, d_s_m=self.d_s_m, circles=self.circles))

    def __call__(self, p: Predicted) -> np.ndarray:
        cav, hdv = p.states[..., 0, :], p.states[..., 1:, :]
        return self.ttc.vehicle_term(cav[..., POSITION], cav[..., VELOCITY], hdv[..., POSITION], hdv[..., VELOCITY])


@checked
@dataclass(frozen=True)
class EdgeTTC(CostTerm):
    """Eq. 5: sum over the two road edges of 1 / TTC_is (the CAV's velocity towards the edge line;
    the gap less `edge_margin_m`)."""

    weight: NonNegativeFloat
    t_safe_s: PositiveFloat = 5.0  # [s]
    edge_margin_m: PositiveFloat = 1.5  # [m] subtracted from the CAV's distance to an edge
    ttc: TTCCost = field(init=False, repr=False, compare=False)
    nonnegative: ClassVar[bool] = True  # 1 / TTC, TTC floored above 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "ttc", TTCCost(t_safe_s=self.t_safe_s, edge_margin_m=self.edge_margin_m))

    def __call__(self, p: Predicted) -> np.ndarray:
        cav = p.states[..., 0, :]
        return self.ttc.edge_term(cav[..., POSITION], cav[..., VELOCITY], p.scene.edges_y)


@checked
@dataclass(frozen=True)
class Crash(CostTerm):
    """1 per step at and after a collision: the dynamics' own (the true simulator's rollouts) and,
    with `predicted`, a collision in the predicted states (footprints of `length_m` x `width_m`
    overlapping, or the CAV reaching a road edge). Not discounted."""

    discounted: ClassVar[bool] = False
    nonnegative: ClassVar[bool] = True  # 0 or 1 a step
    weight: NonNegativeFloat
    predicted: bool = False
    length_m: PositiveFloat = 5.0  # [m] vehicle footprint (highway-env's Vehicle.LENGTH)
    width_m: PositiveFloat = 2.0  # [m]

    def __call__(self, p: Predicted) -> np.ndarray:
        crashed = p.crashed
        if self.predicted:
            crashed = crashed | predicted_crashes(p.states, p.scene.edges_y, self.length_m, self.width_m, DT_S)
        return crashed.astype(np.float64)


@checked
@dataclass(frozen=True)
class Envelope(CostTerm):
    """The stable handling envelope: per step, the m/s^2 by which the commanded longitudinal and
    steady-state lateral accelerations at the predicted speed exceed `margin` x mu g."""

    weight: NonNegativeFloat
    margin: PositiveFloat = 1.0  # [-] share of the friction circle the commands may use
    nonnegative: ClassVar[bool] = True  # an excess, max(., 0)

    def __call__(self, p: Predicted) -> np.ndarray:
        speed = np.linalg.norm(p.states[..., 0, VELOCITY], axis=-1)  # the CAV's, (P, B, H)
        return demand_excess(p.controls, speed, p.scene.scenario, self.margin)
