"""The crash-imminent scenario's parameters: validated dataclasses, units in names.

`ScenarioConfig` holds the keys every family shares (traffic, the follower, the CAV's
controls, physics, rendering) plus one field per registered family
(`pipeline.sim.families`), named after it and holding that family's own parameter dataclass:
`scenario.cut_in.brake_mps2` on the command line, `config={"cut_in": {"brake_mps2": 4}}` for
the env. The class is generated from the registry, so a new family needs no edit here.

`ScenarioConfig.from_dict` is the only way a dict becomes a scenario: unknown keys and
out-of-range values raise `ConfigError` naming the key, so a typo never runs silently
(highway-env's own `configure()` is a plain dict update and would accept it). Each field's
range is declared in its type (`pipeline.checks`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Annotated

import numpy as np

from pipeline.checks import FINITE, FRACTION, NON_NEGATIVE, POSITIVE, RANGED, at_least, at_most, check_fields, is_range, within
from pipeline.errors import ConfigError
from pipeline.sim.dynamics import DRY_ASPHALT_MU, VehicleParams
from pipeline.sim.families import FAMILIES, MIXED, family_choices
from pipeline.sim.families.base import Ranged, between, draw

SPEEDS_MPS = (15.0, 20.0, 25.0)
MAX_SPEED_MPS = 70.0  # [m/s] the fastest traffic a scenario may start at
"""The paper's nominal traffic speeds [m/s]: warm-up cycles through them, benchmarks report each."""

TRAFFIC_KEYS = ("traffic_speed_delta_mps", "traffic_time_headway_s", "traffic_politeness", "traffic_delta")
"""The per-vehicle draws of a background vehicle (after its lane and x), in draw order."""

FOLLOWER_KEYS = ("follower_behind_m", "reaction_delay_s", "follower_time_headway_s", "follower_min_gap_m")
"""The shared keys that may be ranges (drawn per episode), like every family parameter."""


def _field_names(cls) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls))


Positive = Annotated[float, POSITIVE]
NonNegative = Annotated[float, NON_NEGATIVE]


@dataclass
class CommonScenarioConfig:
    """The scenario keys every family shares; `ScenarioConfig` adds one field per family.

    Longitudinal offsets are centre to centre along the road; vehicles are 5 m long, 2 m wide.
    """

    # --- traffic ---
    family: str = MIXED  # a registered family (pipeline.sim.families) or `mixed`
    speed: Annotated[float, POSITIVE, at_most(MAX_SPEED_MPS, "70 m/s (252 km/h)")] = 20.0  # [m/s] nominal initial speed of the traffic (paper: 15, 20, 25)
    speed_noise: Annotated[float, within(0.0, 10.0, "m/s")] = 1.0  # [m/s] std of the N(0, .) noise added to each vehicle's speed
    duration: Annotated[float, POSITIVE, at_most(120.0, "120 s")] = 5.0  # [s] episode length; success = reaching it without a collision
    lane_width_m: Annotated[float, within(2.5, 6.0, "m")] = 4.0  # [m] width of each of the 3 lanes

    # --- background traffic: IDM/MOBIL drivers in all three lanes, ahead of and behind the CAV ---
    # (per vehicle at reset: a lane, a start x in the span, clear of every vehicle in that lane by
    # one length plus `traffic_gap_s` at its speed, and one draw of each range below)
    traffic_vehicles: int = 0  # extra HDVs (role `traffic`); the hard preset uses 8
    traffic_span_m: Annotated[list, RANGED, FINITE] = between(-100.0, 120.0)  # [m] where they start along x, relative to the CAV
    traffic_gap_s: NonNegative = 0.6  # [s] least time gap at reset to any vehicle in the same lane
    traffic_speed_delta_mps: Annotated[Ranged, RANGED, FINITE] = between(-3.0, 3.0)  # [m/s] speed (and desired speed) vs the nominal
    traffic_time_headway_s: Annotated[Ranged, RANGED, POSITIVE] = between(1.0, 2.0)  # [s] IDM desired time headway
    traffic_politeness: Annotated[Ranged, RANGED, FRACTION] = between(0.0, 0.5)  # [-] MOBIL politeness (0: selfish)
    traffic_delta: Annotated[Ranged, RANGED, POSITIVE] = between(3.5, 4.5)  # [-] IDM acceleration exponent (highway-env's DELTA_RANGE)

    # --- sensing: the vehicles within range, nearest first; Gaussian noise on the observed HDV
    # states (the truth drives the simulation and the success check) ---
    sensor_range_m: Annotated[float, POSITIVE, at_most(1000.0, "1000 m")] = 150.0  # [m] HDVs farther than this (centre to centre) are not observed
    sensor_noise_pos_m: NonNegative = 0.0  # [m] std of the noise on each HDV's observed x and y
    sensor_noise_vel_mps: NonNegative = 0.0  # [m/s] std of the noise on each HDV's observed vx and vy

    # --- the follower HDV, every family: a tailgating IDM driver reacting late ---
    # (fixed values or ranges [low, high] drawn per episode, like a family's parameters)
    follower_behind_m: Annotated[Ranged, RANGED, at_least(5.0, "one vehicle length (5 m)")] = between(8.0, 10.0)  # [m] follower HDV behind the CAV (centre to centre), CAV's lane
    reaction_delay_s: Annotated[Ranged, RANGED, NON_NEGATIVE] = between(0.6, 1.0)  # [s] delay between what it sees and how it reacts
    follower_time_headway_s: Annotated[Ranged, RANGED, POSITIVE] = between(0.5, 0.8)  # [s] IDM desired time headway
    follower_min_gap_m: Annotated[Ranged, RANGED, NON_NEGATIVE] = 2.0  # [m] IDM jam distance (bumper to bumper)

    # --- the CAV's control transfer logic (paper: gas/brake exclusive, wheel +-0.1 per step) ---
    throttle_level: Annotated[float, FRACTION] = 0.6  # [0-1] pedal position applied by a `gas` action
    brake_level: Annotated[float, FRACTION] = 1.0  # [0-1] pedal position applied by a `brake` action
    max_accel_mps2: Annotated[float, POSITIVE, at_most(15.0, "15 m/s^2")] = 5.0  # [m/s^2] acceleration at full throttle
    max_decel_mps2: Annotated[float, POSITIVE, at_most(15.0, "15 m/s^2")] = 8.0  # [m/s^2] deceleration at full brake
    steering_step: Annotated[float, POSITIVE, at_most(1.0, "1 (the wheel range is [-1, 1])")] = 0.1  # wheel units moved by a left/right action (wheel in [-1, 1])
    max_steering_rad: Annotated[float, POSITIVE, at_most(1.0, "1 rad")] = 0.25  # [rad] front-wheel angle at full wheel lock (|wheel| = 1)

    # --- physics, every vehicle (pipeline/sim/dynamics.py: single track, Pacejka tyres, BMW 320i) ---
    friction_coefficient: Annotated[float, POSITIVE, at_most(1.5, "1.5 (racing tyres on dry asphalt)")] = DRY_ASPHALT_MU  # [-] mu: |acceleration| <= mu * 9.81 m/s^2; wet: 0.6
    steering_rate_radps: Annotated[float, POSITIVE, at_most(10.0, "10 rad/s")] = 0.4  # [rad/s] front-wheel angle rate limit (CommonRoad's BMW 320i)
    brake_build_up_s: Annotated[float, POSITIVE, at_most(5.0, "5 s")] = 0.3  # [s] from the brake command to full braking force (and for release)
    throttle_build_up_s: Annotated[float, POSITIVE, at_most(5.0, "5 s")] = 0.5  # [s] from no drive force to full throttle (`max_accel_mps2`)

    # --- rendering ---
    screen_width: Annotated[int, POSITIVE] = 800  # [px]
    screen_height: Annotated[int, POSITIVE] = 200  # [px]
    scaling: Positive = 5.5  # [px/m]

    def __post_init__(self) -> None:
        if self.family not in family_choices():
            raise ConfigError(f"scenario.family: must be one of {family_choices()}, got {self.family!r}")
        check_fields(self, "scenario.")
        self._check_traffic()
        for name, family in FAMILIES.items():
            if not isinstance(getattr(self, name, None), family.params):
                raise ConfigError(f"scenario.{name}: must be a {family.params.__name__}, got {getattr(self, name, None)!r}")

    def _check_traffic(self) -> None:
        n = self.traffic_vehicles
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ConfigError(f"scenario.traffic_vehicles: must be a non-negative integer, got {n!r}")
        if not is_range(self.traffic_span_m):
            raise ConfigError(f"scenario.traffic_span_m: must be a range [low, high] of x [m], got {self.traffic_span_m!r}")
        # random placement fills about 3/4 of a lane's slots (sequential adsorption); ask for at
        # most half of them, less the scenario's 4 vehicles, or reset could not place them
        fastest = self.speed + 3 * self.speed_noise + max(np.atleast_1d(self.traffic_speed_delta_mps))
        slot = 5.0 + self.traffic_gap_s * max(fastest, 0.0)
        span = self.traffic_span_m[1] - self.traffic_span_m[0]
        room = int(3 * span / slot / 2) - 4
        if n > max(room, 0):
            raise ConfigError(
                f"scenario.traffic_vehicles: {n} do not fit in traffic_span_m={list(self.traffic_span_m)} at "
                f"traffic_gap_s={self.traffic_gap_s} and speed {self.speed} m/s (room for {max(room, 0)}): "
                "widen the span, shorten the gap or place fewer"
            )

    def drawn_traffic_vehicle(self, rng) -> dict[str, float]:
        """One background vehicle's behaviour (`TRAFFIC_KEYS`): one `rng.uniform` each, in order."""
        return {name: draw(getattr(self, name), rng) for name in TRAFFIC_KEYS}

    def vehicle_params(self) -> VehicleParams:
        """The physics every vehicle of the scenario shares."""
        return VehicleParams(
            friction_coefficient=self.friction_coefficient,
            max_steering_rad=self.max_steering_rad,
            steering_rate_radps=self.steering_rate_radps,
            max_accel_mps2=self.max_accel_mps2,
            max_decel_mps2=self.max_decel_mps2,
            throttle_build_up_s=self.throttle_build_up_s,
            brake_build_up_s=self.brake_build_up_s,
        )

    def drawn_follower(self, rng) -> dict[str, float]:
        """This episode's follower keys (`FOLLOWER_KEYS`): one `rng.uniform` each, in order."""
        return {name: draw(getattr(self, name), rng) for name in FOLLOWER_KEYS}

    def family_params(self, family: str):
        """The parameter dataclass of a registered `family` (not `mixed`)."""
        return getattr(self, family)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return _field_names(cls)

    @classmethod
    def from_dict(cls, values: Mapping | None) -> "ScenarioConfig":
        """A validated scenario from flat shared keys plus `{family: {key: value}}` nodes."""
        values = dict(values or {})
        unknown = sorted(set(values) - set(cls.keys()))
        if unknown:
            raise ConfigError(f"unknown scenario config key(s) {unknown}; valid keys: {list(cls.keys())}")
        for name, family in FAMILIES.items():
            if isinstance(values.get(name), Mapping):
                values[name] = _family_from_dict(family.params, name, values[name])
        return cls(**values)

    def merged(self, overrides: Mapping | None) -> "ScenarioConfig":
        """This scenario with `overrides` applied; a family node is updated key by key."""
        values = self.to_dict()
        for key, value in (overrides or {}).items():
            if key in FAMILIES and isinstance(value, Mapping):
                values[key] = {**values[key], **value}
            else:
                values[key] = value
        return self.from_dict(values)

    def to_dict(self) -> dict:
        """Shared keys flat, each family's parameters as a nested dict under its name."""
        return dataclasses.asdict(self)


def _family_from_dict(params: type, name: str, values: Mapping):
    unknown = sorted(set(values) - set(_field_names(params)))
    if unknown:
        keys = [f"{name}.{k}" for k in unknown]
        raise ConfigError(f"unknown scenario config key(s) {keys}; valid keys of {name}: {list(_field_names(params))}")
    return params(**values)


def _with_family_fields(common: type) -> type:
    """`common` plus one field per registered family, `<name>: <its FamilyParams>`."""
    clash = sorted(set(FAMILIES) & set(_field_names(common)))
    if clash:
        raise ValueError(f"family names {clash} clash with shared scenario keys")
    cls = dataclasses.make_dataclass(
        "ScenarioConfig",
        [(name, family.params, field(default_factory=family.params)) for name, family in FAMILIES.items()],
        bases=(common,),
    )
    cls.__module__ = __name__  # picklable, and named so in schema errors
    cls.__doc__ = (
        "The scenario: the keys every family shares (`CommonScenarioConfig`) plus one field per\n"
        "registered family, `<family>: <its parameter dataclass>` (generated from the registry)."
    )
    return cls


ScenarioConfig = _with_family_fields(CommonScenarioConfig)
