"""The crash-imminent scenario's parameters: one validated dataclass, units in names.

`ScenarioConfig.from_dict` is the only way a dict becomes a scenario: unknown keys and
out-of-range values raise `ConfigError` naming the key, so a typo never runs silently
(highway-env's own `configure()` is a plain dict update and would accept it).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

from pipeline.errors import ConfigError
from pipeline.sim.dynamics import DRY_ASPHALT_MU, VehicleParams

FAMILIES = ("side_left", "side_right", "cut_in", "mixed")
"""Scenario families; `mixed` draws one of the other three per episode."""

CONCRETE_FAMILIES = FAMILIES[:-1]


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ConfigError(f"{name} must be a positive number, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise ConfigError(f"{name} must be a non-negative number, got {value!r}")


def _fraction(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 <= value <= 1):
        raise ConfigError(f"{name} must lie in [0, 1], got {value!r}")


@dataclass
class ScenarioConfig:
    """Every geometry and behaviour parameter of the scenario.

    Longitudinal offsets are centre to centre along the road; vehicles are 5 m long, 2 m wide.
    """

    # --- traffic ---
    family: str = "mixed"  # one of FAMILIES
    speed: float = 20.0  # [m/s] nominal initial speed of the traffic (paper: 15, 20, 25)
    speed_noise: float = 1.0  # [m/s] std of the N(0, .) noise added to each vehicle's speed
    duration: float = 5.0  # [s] episode length; success = reaching it without a collision
    lane_width_m: float = 4.0  # [m] width of each of the 3 lanes

    # --- geometry (initial positions relative to the CAV, centre to centre) ---
    at_fault_ahead_m: float = 1.0  # [m] at-fault HDV ahead of the CAV (side families), adjacent lane
    blind_spot_sync: bool = True  # side families: shift the at-fault's start by its relative speed so it
    # is at_fault_ahead_m ahead of the CAV halfway through its lane change (else: at t = 0)
    cut_in_ahead_m: float = 10.0  # [m] at-fault HDV ahead of the CAV in the cut_in family
    lead_ahead_m: float = 15.0  # [m] slower lead HDV ahead of the at-fault HDV, same lane
    follower_behind_m: float = 9.0  # [m] follower HDV behind the CAV, CAV's lane
    lead_speed_delta_mps: float = -2.0  # [m/s] lead's speed relative to `speed`

    # --- the at-fault HDV's scripted aggressive lane change ---
    lane_change_start_s: float = 0.2  # [s] when it starts steering into the CAV's lane
    lane_change_duration_s: float = 2.0  # [s] duration of the cosine lateral profile, lane to lane
    cut_in_brake_mps2: float = 6.0  # [m/s^2] cut_in: its braking once in the CAV's lane
    cut_in_brake_after_s: float = 0.8  # [s] cut_in: braking starts this long after the change starts
    cut_in_speed_drop_mps: float = 8.0  # [m/s] cut_in: it brakes until it has shed this much speed

    # --- the follower HDV: a tailgating IDM driver reacting late ---
    reaction_delay_s: float = 0.8  # [s] delay between what it sees and how it reacts
    follower_time_headway_s: float = 0.6  # [s] IDM desired time headway
    follower_min_gap_m: float = 2.0  # [m] IDM jam distance (bumper to bumper)

    # --- the CAV's control transfer logic (paper: gas/brake exclusive, wheel +-0.1 per step) ---
    throttle_level: float = 0.6  # [0-1] pedal position applied by a `gas` action
    brake_level: float = 1.0  # [0-1] pedal position applied by a `brake` action
    max_accel_mps2: float = 5.0  # [m/s^2] acceleration at full throttle
    max_decel_mps2: float = 8.0  # [m/s^2] deceleration at full brake
    steering_step: float = 0.1  # wheel units moved by a left/right action (wheel in [-1, 1])
    max_steering_rad: float = 0.25  # [rad] front-wheel angle at full wheel lock (|wheel| = 1)

    # --- physics, every vehicle (pipeline/sim/dynamics.py: single track, Pacejka tyres, BMW 320i) ---
    friction_coefficient: float = DRY_ASPHALT_MU  # [-] mu: |acceleration| <= mu * 9.81 m/s^2; wet: 0.6
    steering_rate_radps: float = 0.4  # [rad/s] front-wheel angle rate limit (CommonRoad's BMW 320i)
    brake_build_up_s: float = 0.3  # [s] from the brake command to full braking force (and for release)
    throttle_build_up_s: float = 0.5  # [s] from no drive force to full throttle (`max_accel_mps2`)

    # --- rendering ---
    screen_width: int = 800  # [px]
    screen_height: int = 200  # [px]
    scaling: float = 5.5  # [px/m]

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ConfigError(f"family must be one of {FAMILIES}, got {self.family!r}")
        _positive("speed", self.speed)
        _positive("duration", self.duration)
        _positive("lane_width_m", self.lane_width_m)
        _positive("lane_change_duration_s", self.lane_change_duration_s)
        _positive("max_accel_mps2", self.max_accel_mps2)
        _positive("max_decel_mps2", self.max_decel_mps2)
        _positive("steering_step", self.steering_step)
        _positive("max_steering_rad", self.max_steering_rad)
        _positive("friction_coefficient", self.friction_coefficient)
        _positive("steering_rate_radps", self.steering_rate_radps)
        _positive("brake_build_up_s", self.brake_build_up_s)
        _positive("throttle_build_up_s", self.throttle_build_up_s)
        _positive("follower_time_headway_s", self.follower_time_headway_s)
        _positive("scaling", self.scaling)
        _positive("screen_width", self.screen_width)
        _positive("screen_height", self.screen_height)
        for name in (
            "speed_noise",
            "at_fault_ahead_m",
            "cut_in_ahead_m",
            "lead_ahead_m",
            "follower_behind_m",
            "lane_change_start_s",
            "cut_in_brake_mps2",
            "cut_in_brake_after_s",
            "cut_in_speed_drop_mps",
            "reaction_delay_s",
            "follower_min_gap_m",
        ):
            _non_negative(name, getattr(self, name))
        if not math.isfinite(self.lead_speed_delta_mps):
            raise ConfigError(f"lead_speed_delta_mps must be finite, got {self.lead_speed_delta_mps!r}")
        _fraction("throttle_level", self.throttle_level)
        _fraction("brake_level", self.brake_level)
        if self.steering_step > 1:
            raise ConfigError(f"steering_step must be at most 1 (the wheel range is [-1, 1]), got {self.steering_step}")
        if self.lead_ahead_m < 5.0:
            raise ConfigError(f"lead_ahead_m must be at least one vehicle length (5 m), got {self.lead_ahead_m}")
        if self.follower_behind_m < 5.0:
            raise ConfigError(
                f"follower_behind_m must be at least one vehicle length (5 m), got {self.follower_behind_m}"
            )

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

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_dict(cls, values: dict | None) -> "ScenarioConfig":
        values = dict(values or {})
        unknown = sorted(set(values) - set(cls.keys()))
        if unknown:
            raise ConfigError(f"unknown scenario config key(s) {unknown}; valid keys: {list(cls.keys())}")
        return cls(**values)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)
