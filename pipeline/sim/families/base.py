"""What every scenario family is made of: a parameter dataclass and a builder that places
its vehicles in a `Scene`.

The environment (`pipeline.sim.env.CrashImminentEnv`) owns what all families share: the road,
the CAV in the middle lane, each role's initial speed (the nominal `speed` plus the episode's
noise), the physics, and the tailgating follower behind the CAV (`follower_*` keys). A family
places the rest, the HDVs of `FAMILY_ROLES`, and draws whatever it randomises from
`scene.rng` (the env's generator: the draws are part of the seed's episode).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated, Any, ClassVar

import numpy as np

from pipeline.checks import FINITE, NON_NEGATIVE, POSITIVE, RANGED, check_fields, is_range

if TYPE_CHECKING:  # the registry is read by the config schema: no highway-env import here
    from highway_env.road.road import Road
    from highway_env.vehicle.kinematics import Vehicle

    from pipeline.sim.config import ScenarioConfig
    from pipeline.sim.dynamics import VehicleParams

Ranged = Any
"""The type of a behaviour parameter: a fixed number or a range `[low, high]` drawn uniformly
per episode (`draw`). `Any` because OmegaConf types no number-or-list union."""

RangedFinite = Annotated[Ranged, RANGED, FINITE]
RangedPositive = Annotated[Ranged, RANGED, POSITIVE]
RangedNonNegative = Annotated[Ranged, RANGED, NON_NEGATIVE]
"""Behaviour parameters with their declared range (`pipeline.checks`), checked end by end."""


def draw(value, rng) -> float:
    """One episode's value of a fixed value or a range `[low, high]`: always exactly one
    `rng.uniform` call (a fixed value v is `uniform(v, v) == v`), so fixing a parameter to the
    value an episode drew replays that episode, every later draw included."""
    low, high = value if is_range(value) else (value, value)
    return float(rng.uniform(low, high))


def between(low: float, high: float):
    """A dataclass field defaulting to the range `[low, high]`."""
    return field(default_factory=lambda: [low, high])


FAMILY_ROLES = ("at_fault", "lead")
"""The roles a family's builder places (the env places the CAV and the follower)."""


@dataclass
class FamilyParams:
    """Base of a family's parameters: one field per behaviour or geometry value, units in the
    name, its range declared in its type (`RangedPositive`, ...) and checked at construction with
    `self.key(field)` as the key name. They are set as `scenario.<family>.<field>` (command line)
    or `config={"<family>": {...}}`.

    Every number field is `Ranged`: a fixed value or `[low, high]`, drawn per episode from the
    env's generator by `drawn` (booleans are switches, never drawn)."""

    FAMILY: ClassVar[str] = ""  # the registered family name; set by every registered class
    KIND: ClassVar[str] = "stochastic"  # the registry's kind (`registry.KINDS`): grids set "grid"

    def key(self, name: str) -> str:
        """The dotted config key of field `name`, e.g. `scenario.cut_in.brake_mps2`."""
        return f"scenario.{self.FAMILY}.{name}"

    def __post_init__(self) -> None:
        check_fields(self, f"scenario.{self.FAMILY}.")

    def drawn(self, rng: np.random.Generator) -> "FamilyParams":
        """This episode's parameters: every number field drawn (one `rng.uniform` each, in
        field order, fixed values included), booleans kept."""
        values = {
            f.name: getattr(self, f.name) if isinstance(getattr(self, f.name), bool) else draw(getattr(self, f.name), rng)
            for f in dataclasses.fields(self)
        }
        return dataclasses.replace(self, **values)

    def nominal(self) -> dict[str, Any]:
        """Every field fixed: a range at its midpoint, a fixed value as it is. The family's
        nominal episode, for tests and demonstrations of one scripted error
        (`config={family: params.nominal()}`)."""
        return {
            f.name: (sum(v) / 2 if is_range(v := getattr(self, f.name)) else v) for f in dataclasses.fields(self)
        }

    def flat(self) -> dict[str, Any]:
        """`{"<family>.<field>": value}` of every field (for `info["scenario_params"]`)."""
        return {f"{self.FAMILY}.{f.name}": getattr(self, f.name) for f in dataclasses.fields(self)}

    def fixed_scene(self, scenario: "ScenarioConfig") -> "FixedScene | None":
        """What this episode fixes of the shared scene (speeds, follower, length): None for a
        stochastic family (the env draws them); a grid cell fixes all three."""
        return None


@dataclass(frozen=True)
class FixedScene:
    """The shared parts of a scene that a deterministic grid cell fixes instead of the env's
    draws and keys: every role's initial speed (no noise), where the follower starts (out of
    reach: the regulation's tests have no following traffic), how long the episode lasts, and
    the sensor's range (a test's vehicles stay observed once passed; the learned planners'
    rollouts need at least one observed HDV)."""

    speeds_mps: Mapping[str, float]  # [m/s] initial speed of each role (ROLES)
    follower: Mapping[str, float]  # the follower's keys (`config.FOLLOWER_KEYS`): its start behind the CAV and its driving
    duration_s: float  # [s] the episode's length
    sensor_range_m: float = float("inf")  # [m] centre to centre


@dataclass(frozen=True)
class Scene:
    """What a builder places vehicles with, at reset."""

    road: Road
    scenario: ScenarioConfig  # the shared keys (lane_width_m, ...)
    speeds: Mapping[str, float]  # [m/s] initial speed of each role (ROLES), noise included
    rng: np.random.Generator  # the env's generator
    vehicle_params: VehicleParams  # the physics every vehicle shares
    cav_lane: int  # the CAV's lane index (lane 0 is the leftmost)
    drawn: dict = field(default_factory=dict)  # what the builder drew itself ({"<family>.<name>": value})

    def lane_y_m(self, lane: int) -> float:
        """y [m] of the centre line of `lane`."""
        return lane * self.scenario.lane_width_m

    def draw_adjacent_lane(self, key: str) -> int:
        """One of the two lanes beside the CAV's, drawn uniformly (one `rng.choice`) and recorded
        as `drawn[key]` (e.g. `cut_in.lane`)."""
        lane = int(self.rng.choice([self.cav_lane - 1, self.cav_lane + 1]))
        self.drawn[key] = lane
        return lane


Builder = Callable[[FamilyParams, Scene], "dict[str, Vehicle]"]
"""(params, scene) -> {role: vehicle} for every role of FAMILY_ROLES, created in that order."""


@dataclass(frozen=True)
class Family:
    """A registered scenario family: its name, parameter dataclass and builder."""

    name: str
    params: type[FamilyParams]
    build: Builder
