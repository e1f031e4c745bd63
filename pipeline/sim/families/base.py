"""What every scenario family is made of: a parameter dataclass and a builder that places
its vehicles in a `Scene`.

The environment (`pipeline.sim.env.CrashImminentEnv`) owns what all families share: the road,
the CAV in the middle lane, each role's initial speed (the nominal `speed` plus the episode's
noise), the physics, and the tailgating follower behind the CAV (`follower_*` keys). A family
places the rest, the HDVs of `FAMILY_ROLES`, and draws whatever it randomises from
`scene.rng` (the env's generator: the draws are part of the seed's episode).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

if TYPE_CHECKING:  # the registry is read by the config schema: no highway-env import here
    from highway_env.road.road import Road
    from highway_env.vehicle.kinematics import Vehicle

    from pipeline.sim.config import ScenarioConfig
    from pipeline.sim.dynamics import VehicleParams

FAMILY_ROLES = ("at_fault", "lead")
"""The roles a family's builder places (the env places the CAV and the follower)."""


@dataclass
class FamilyParams:
    """Base of a family's parameters: one field per behaviour or geometry value, units in the
    name, each range-checked in `__post_init__` with `self.key(field)` as the key name. They
    are set as `scenario.<family>.<field>` (command line) or `config={"<family>": {...}}`."""

    FAMILY: ClassVar[str] = ""  # the registered family name; set by every registered class

    def key(self, name: str) -> str:
        """The dotted config key of field `name`, e.g. `scenario.cut_in.brake_mps2`."""
        return f"scenario.{self.FAMILY}.{name}"


@dataclass(frozen=True)
class Scene:
    """What a builder places vehicles with, at reset."""

    road: Road
    scenario: ScenarioConfig  # the shared keys (lane_width_m, ...)
    speeds: Mapping[str, float]  # [m/s] initial speed of each role (ROLES), noise included
    rng: np.random.Generator  # the env's generator
    vehicle_params: VehicleParams  # the physics every vehicle shares
    cav_lane: int  # the CAV's lane index (lane 0 is the leftmost)

    def lane_y_m(self, lane: int) -> float:
        """y [m] of the centre line of `lane`."""
        return lane * self.scenario.lane_width_m


Builder = Callable[[FamilyParams, Scene], "dict[str, Vehicle]"]
"""(params, scene) -> {role: vehicle} for every role of FAMILY_ROLES, created in that order."""


@dataclass(frozen=True)
class Family:
    """A registered scenario family: its name, parameter dataclass and builder."""

    name: str
    params: type[FamilyParams]
    build: Builder
