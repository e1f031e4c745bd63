"""UN R157 (ALKS) test grids: `r157_cut_in`, `r157_cut_out`, `r157_lead_brake`.

The axes follow the public OpenSCENARIO catalogue of the regulation's tests
(asam-oss/OSC-ALKS-scenarios, `logical_scenarios/*_variation.xosc`; docs/regulatory.md says
which file and parameter each range comes from), with the project's speeds (15, 20, 25 m/s =
54, 72, 90 km/h) and the amended regulation's 130 km/h added to the ego speed axis. Defaults
are a coarser step than the catalogue's where the full product would be thousands of cells; the
catalogue's own steps are a config override away (`scenario.r157_cut_in.gap_m.range=[0,60,10]`).

Every cell starts its event `LEAD_IN_S` after reset, at the catalogue's trigger condition, and
runs `SETTLE_S` past the point where the CAV, driving on unchanged, would have reached the other
vehicle (or the lane change ends, if later). Vehicles are highway-env's 5 m x 2 m boxes on the
project's friction-limited physics: a lead braking at 6 m/s^2 on a wet road gets what its tyres
give (mu g = 5.9 m/s^2 at mu 0.6).
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Mapping

from pipeline.errors import ConfigError
from pipeline.sim.families.base import FixedScene, Scene
from pipeline.sim.families.grid import (
    follower_out_of_reach,
    KPH,
    OUT_OF_REACH_FASTER_MPS,
    Axis,
    GridParams,
    delivered_brake_command_mps2,
    lane_change_duration_s,
    out_of_reach_lead,
)
from pipeline.sim.families.registry import register_family

if TYPE_CHECKING:
    from highway_env.vehicle.kinematics import Vehicle

LEAD_IN_S = 0.5  # [s] from reset to the catalogue's trigger (the lane change, the braking)
SETTLE_S = 4.0  # [s] the episode runs on this long after the conflict point (a C&C stop at 130 km/h takes 5.9 s from perception)
VEHICLE_LENGTH_M = 5.0  # highway-env's Vehicle.LENGTH
VEHICLE_WIDTH_M = 2.0  # highway-env's Vehicle.WIDTH
# the scenario's defaults, for which a cell's feasibility is decided (the grid is config, built before any scene)
DESIGN_LANE_WIDTH_M = 4.0  # [m] lane_width_m
DESIGN_MAX_STEERING_RAD = 0.25  # [rad] max_steering_rad
DESIGN_STEERING_RATE_RADPS = 0.4  # [rad/s] steering_rate_radps
STEERING_MARGIN = 0.8  # a lane change may ask for this share of the wheel's angle and rate

INTRUSION_M = 0.3  # [m] R157 cut-in: lane intrusion at which the TTC is taken
MUST_AVOID_DECEL_MPS2 = 6.0  # [m/s^2] R157 cut-in: TTC > v_rel / (2 x 6 m/s^2) + 0.35 s must be avoided
MUST_AVOID_MARGIN_S = 0.35  # [s]

LOST_CONTROL_RAD = 0.2  # [rad] a cutting-in car whose heading exceeds its lane change's own peak by more has lost control
RECOVERY_S = 2.0  # [s] after its lane change, in which the cutting-in car must settle in its new lane

SIDE_LANE = {"left": 0, "right": 2}  # the adjacent lane on each side of the CAV's (lane 1)
SIDES = tuple(SIDE_LANE)


def other_side(side: str) -> str:
    return "right" if side == "left" else "left"


def min_time_gap_s(speed_kph: float) -> float:
    """[s] R157's minimum following time gap at a speed (5.2.3.3, as esmini's R157 controller
    implements it: 1.0 + v / 100 s at 10 km/h and above, linear from 1.0 s at 7.2 km/h below):
    the catalogue's lead-braking pairs (7.2 km/h, 1.0 s) ... (60 km/h, 1.6 s) lie on it."""
    if speed_kph < 10.0:
        return 1.0 + (max(2.0, speed_kph / KPH) - 2.0) / 7.8
    return 1.0 + speed_kph / 100.0


def intrusion_time_s(lane_change_s: float, lane_width_m: float) -> float:
    """[s] after a cosine lane change starts, when the changing car's near side is `INTRUSION_M`
    inside the target lane (its centre has moved width/2 - car width/2 + intrusion)."""
    moved = lane_width_m / 2 - VEHICLE_WIDTH_M / 2 + INTRUSION_M
    return lane_change_s * math.acos(1.0 - 2.0 * moved / lane_width_m) / math.pi


def lane_change_drivable(lateral_speed_mps: float, speed_mps: float) -> bool:
    """Whether the project's car can drive the catalogue's lane change at this speed: the
    cosine profile's peak path curvature 2 vy^2 / (W u^2) needs a front-wheel angle of
    wheelbase x curvature (kinematic), which changes at up to that angle x 2 vy / W; both must
    stay within `STEERING_MARGIN` of the wheel's limits. Slow cars asked for a fast lane change
    (a 3 m/s lateral speed at 20 km/h) fail this: the cell is left out, not driven wrongly."""
    from pipeline.sim.dynamics import BMW_320I

    wheelbase_m = BMW_320I["cog_to_front_m"] + BMW_320I["cog_to_rear_m"]
    angle = wheelbase_m * 2.0 * lateral_speed_mps**2 / (DESIGN_LANE_WIDTH_M * speed_mps**2)
    rate = angle * 2.0 * lateral_speed_mps / DESIGN_LANE_WIDTH_M
    return angle <= STEERING_MARGIN * DESIGN_MAX_STEERING_RAD and rate <= STEERING_MARGIN * DESIGN_STEERING_RATE_RADPS


@functools.lru_cache(maxsize=1024)
def lane_change_holds(scenario_json: str, until_s: float, peak_heading_rad: float) -> bool:
    """Whether the cutting-in car of the cell that `scenario_json` (a ScenarioConfig's
    `to_dict()`, its cell selected) selects drives its lane change on that road: its heading stays
    within `LOST_CONTROL_RAD` of the lane change's own peak (`peak_heading_rad`) until `until_s`
    (the lane change's end and `RECOVERY_S`) or until it meets the CAV (which keeps its lane and
    pedals off). Cached per cell and road."""
    from pipeline.sim.actions import KEEP
    from pipeline.sim.env import DT_S, CrashImminentEnv

    env = CrashImminentEnv(config=json.loads(scenario_json))
    env.reset(seed=0)
    car = env.road.vehicles[env.vehicle_roles.index("at_fault")]
    for _ in range(int(math.ceil(until_s / DT_S))):
        _, _, terminated, truncated, _ = env.step(KEEP)
        if abs(math.remainder(car.heading, 2 * math.pi)) > peak_heading_rad + LOST_CONTROL_RAD:
            return False
        if terminated or truncated:
            break
    return True


def _positive_points(params: GridParams, points: Mapping[str, tuple], names: tuple[str, ...]) -> None:
    for name in names:
        if any(v <= 0 for v in points[name]):
            raise ConfigError(f"{params.key(name)} values must be positive, got {list(points[name])}")


def _common_speeds(cav_mps: float, at_fault_mps: float) -> dict[str, float]:
    return {"cav": cav_mps, "at_fault": at_fault_mps, "lead": cav_mps + OUT_OF_REACH_FASTER_MPS, "follower": cav_mps}


@dataclass
class R157CutInParams(GridParams):
    """R157 4.4 cut-in (catalogue `alks_scenario_4_4_1_cut_in_no_collision_variation.xosc`): a
    slower car in the adjacent lane starts a sinusoidal lane change into the CAV's lane once the
    longitudinal free-space gap is below `gap_m`, at peak lateral speed `lateral_speed_mps`.
    Catalogue constraints: the cutting-in car drives at 10 km/h or more, and its lateral speed is
    below its speed; left out besides: lane changes the project's car cannot steer
    (`lane_change_drivable`)."""

    FAMILY: ClassVar[str] = "r157_cut_in"
    AXES: ClassVar[tuple[str, ...]] = ("ego_speed_kph", "relative_speed_kph", "gap_m", "lateral_speed_mps", "sides")
    ID_PARTS: ClassVar[dict] = {
        "ego_speed_kph": ("v", "kph"), "relative_speed_kph": ("dv", "kph"), "gap_m": ("gap", "m"),
        "lateral_speed_mps": ("vy", "mps"),
    }  # fmt: skip
    CHOICES: ClassVar[dict] = {"sides": SIDES}
    MAIN_AXES: ClassVar[tuple[str, str]] = ("relative_speed_kph", "gap_m")

    ego_speed_kph: Any = field(default_factory=lambda: Axis(range=[20.0, 60.0, 20.0], values=[54.0, 72.0, 90.0, 130.0]))
    relative_speed_kph: Any = field(default_factory=lambda: Axis(range=[-50.0, -10.0, 20.0]))  # cutting-in car's speed less the CAV's
    gap_m: Any = field(default_factory=lambda: Axis(range=[0.0, 60.0, 20.0]))  # [m] free-space gap at the lane change's start
    lateral_speed_mps: Any = field(default_factory=lambda: Axis(range=[0.5, 3.0, 1.25]))  # [m/s] peak lateral speed
    sides: list = field(default_factory=lambda: ["left"])  # the lane it comes from

    def check_points(self, points) -> None:
        _positive_points(self, points, ("ego_speed_kph", "lateral_speed_mps"))
        if any(v >= 0 for v in points["relative_speed_kph"]):
            raise ConfigError(f"{self.key('relative_speed_kph')} values must be negative (a slower car cuts in), got {list(points['relative_speed_kph'])}")
        if any(v < 0 for v in points["gap_m"]):
            raise ConfigError(f"{self.key('gap_m')} values must be non-negative, got {list(points['gap_m'])}")

    def valid(self, values) -> bool:
        cut_in_kph = values["ego_speed_kph"] + values["relative_speed_kph"]
        vy = values["lateral_speed_mps"]
        return cut_in_kph >= 10.0 - 1e-9 and vy < cut_in_kph / KPH and lane_change_drivable(vy, cut_in_kph / KPH)

    def timing(self, values, lane_width_m: float) -> tuple[float, float]:
        """(lane change duration, time from reset to the point where a CAV driving on reaches
        the cutting-in car's rear) [s]."""
        closing_mps = -values["relative_speed_kph"] / KPH
        return lane_change_duration_s(values["lateral_speed_mps"], lane_width_m), LEAD_IN_S + values["gap_m"] / closing_mps

    def scene(self, values, scenario) -> FixedScene:
        cav = values["ego_speed_kph"] / KPH
        lane_change_s, conflict_s = self.timing(values, scenario.lane_width_m)
        duration = max(LEAD_IN_S + lane_change_s, conflict_s) + SETTLE_S
        speeds = _common_speeds(cav, cav + values["relative_speed_kph"] / KPH)
        return FixedScene(speeds, follower_out_of_reach(cav, duration), duration)

    def must_avoid(self, values, scenario) -> bool | None:
        """R157's rule: a collision is never acceptable when the TTC at 0.3 m of lane intrusion
        exceeds v_rel / (2 x 6 m/s^2) + 0.35 s (both cars at their initial speeds). The rule
        presumes the cut-in the cell specifies: on a road where the cutting-in car cannot hold its
        lane change (`lane_change_holds`; a 3 m/s lateral speed at 28-33 m/s on a wet road
        overshoots into a spin), it does not apply (None)."""
        closing_mps = -values["relative_speed_kph"] / KPH
        lane_change_s, _ = self.timing(values, scenario.lane_width_m)
        gap_at_intrusion_m = values["gap_m"] - closing_mps * intrusion_time_s(lane_change_s, scenario.lane_width_m)
        if gap_at_intrusion_m <= 0:
            return False
        if gap_at_intrusion_m / closing_mps <= closing_mps / (2 * MUST_AVOID_DECEL_MPS2) + MUST_AVOID_MARGIN_S:
            return False
        cell = scenario.merged({"family": self.FAMILY, self.FAMILY: {"cell": self.cell_id(values)}})
        cut_in_mps = (values["ego_speed_kph"] + values["relative_speed_kph"]) / KPH
        peak_heading_rad = math.atan2(values["lateral_speed_mps"], cut_in_mps)
        holds = lane_change_holds(json.dumps(cell.to_dict(), sort_keys=True), LEAD_IN_S + lane_change_s + RECOVERY_S, peak_heading_rad)
        return True if holds else None


def build_cut_in(params: R157CutInParams, scene: Scene) -> dict[str, Vehicle]:
    from pipeline.sim.vehicles import CatalogueLaneChanger  # highway-env: only when a scene is built

    values = params.selected().values
    lane = SIDE_LANE[values["sides"]]
    closing_mps = scene.speeds["cav"] - scene.speeds["at_fault"]
    ahead_m = values["gap_m"] + VEHICLE_LENGTH_M + closing_mps * LEAD_IN_S  # centre to centre at reset
    lane_change_s, _ = params.timing(values, scene.scenario.lane_width_m)
    cut_in = CatalogueLaneChanger(
        scene.road,
        [ahead_m, scene.lane_y_m(lane)],
        0.0,
        scene.speeds["at_fault"],
        params=scene.vehicle_params,
        target_y_m=scene.lane_y_m(scene.cav_lane),
        lane_change_start_s=LEAD_IN_S,
        lane_change_duration_s=lane_change_s,
    )
    return {"at_fault": cut_in, "lead": out_of_reach_lead(scene, SIDE_LANE[other_side(values["sides"])])}


@dataclass
class R157CutOutParams(GridParams):
    """R157 4.5 cut-out (catalogue `alks_scenario_4_5_1_cut_out_fully_blocking_variation.xosc`):
    the lead, 2 s ahead at the CAV's speed, changes out of the CAV's lane once its free-space
    distance to a stationary car ahead in that lane is below `obstacle_distance_m`. Catalogue
    constraint: its lateral speed is below the CAV's speed. Left out: lane changes the project's
    car cannot steer (`lane_change_drivable`), and cells where the lead itself
    cannot clear the stationary car (its near side has not passed the car's far side when it
    gets there, on 4 m lanes), which would be the lead's crash, not a cut-out."""

    FAMILY: ClassVar[str] = "r157_cut_out"
    AXES: ClassVar[tuple[str, ...]] = ("ego_speed_kph", "obstacle_distance_m", "lateral_speed_mps", "sides")
    ID_PARTS: ClassVar[dict] = {"ego_speed_kph": ("v", "kph"), "obstacle_distance_m": ("obst", "m"), "lateral_speed_mps": ("vy", "mps")}
    CHOICES: ClassVar[dict] = {"sides": SIDES}
    MAIN_AXES: ClassVar[tuple[str, str]] = ("ego_speed_kph", "obstacle_distance_m")
    LEAD_HEADWAY_S: ClassVar[float] = 2.0  # [s] the lead's start ahead of the CAV (the catalogue's ds = 2 s x speed)

    ego_speed_kph: Any = field(default_factory=lambda: Axis(range=[20.0, 60.0, 20.0], values=[54.0, 72.0, 90.0, 130.0]))
    obstacle_distance_m: Any = field(default_factory=lambda: Axis(range=[10.0, 100.0, 30.0]))  # [m] lead's front to the obstacle at the lane change's start
    lateral_speed_mps: Any = field(default_factory=lambda: Axis(range=[0.5, 3.0, 1.25]))  # [m/s] the lead's peak lateral speed
    sides: list = field(default_factory=lambda: ["left"])  # the lane the lead changes to

    def check_points(self, points) -> None:
        _positive_points(self, points, ("ego_speed_kph", "obstacle_distance_m", "lateral_speed_mps"))

    def valid(self, values) -> bool:
        speed = values["ego_speed_kph"] / KPH
        lane_change_s = lane_change_duration_s(values["lateral_speed_mps"], DESIGN_LANE_WIDTH_M)
        clear_s = lane_change_s * math.acos(1.0 - 2.0 * VEHICLE_WIDTH_M / DESIGN_LANE_WIDTH_M) / math.pi
        vy = values["lateral_speed_mps"]
        return vy < speed and lane_change_drivable(vy, speed) and clear_s < values["obstacle_distance_m"] / speed

    def scene(self, values, scenario) -> FixedScene:
        speed = values["ego_speed_kph"] / KPH
        lane_change_s = lane_change_duration_s(values["lateral_speed_mps"], scenario.lane_width_m)
        reach_s = LEAD_IN_S + self.LEAD_HEADWAY_S + values["obstacle_distance_m"] / speed
        duration = max(reach_s, LEAD_IN_S + lane_change_s) + SETTLE_S
        return FixedScene(_common_speeds(speed, speed), follower_out_of_reach(speed, duration), duration)


def build_cut_out(params: R157CutOutParams, scene: Scene) -> dict[str, Vehicle]:
    from pipeline.sim.vehicles import CatalogueLaneChanger, ParkedVehicle  # highway-env: only when a scene is built

    values = params.selected().values
    speed = scene.speeds["cav"]
    lead_x = params.LEAD_HEADWAY_S * speed
    lane_y = scene.lane_y_m(scene.cav_lane)
    lead = CatalogueLaneChanger(
        scene.road,
        [lead_x, lane_y],
        0.0,
        scene.speeds["at_fault"],
        params=scene.vehicle_params,
        target_y_m=scene.lane_y_m(SIDE_LANE[values["sides"]]),
        lane_change_start_s=LEAD_IN_S,
        lane_change_duration_s=lane_change_duration_s(values["lateral_speed_mps"], scene.scenario.lane_width_m),
    )
    obstacle_x = lead_x + VEHICLE_LENGTH_M + values["obstacle_distance_m"] + speed * LEAD_IN_S
    return {"at_fault": lead, "lead": ParkedVehicle(scene.road, [obstacle_x, lane_y], params=scene.vehicle_params)}


@dataclass
class R157LeadBrakeParams(GridParams):
    """R157 4.3 lead vehicle emergency braking (catalogue
    `alks_scenario_4_3_2_follow_lead_vehicle_emergency_brake_variation.xosc`): the lead, at the
    CAV's speed `time_headway_s` ahead (free space over speed), brakes at `lead_decel_mps2` to a
    standstill. The catalogue pairs each speed with R157's minimum time gap (7.2 km/h: 1.0 s ...
    60 km/h: 1.6 s); the grid is their full product, its headway axis extended to the amended
    regulation's gap at 130 km/h (2.3 s). Left at 0: the catalogue's lateral offset of the lead."""

    FAMILY: ClassVar[str] = "r157_lead_brake"
    AXES: ClassVar[tuple[str, ...]] = ("ego_speed_kph", "time_headway_s", "lead_decel_mps2")
    ID_PARTS: ClassVar[dict] = {"ego_speed_kph": ("v", "kph"), "time_headway_s": ("thw", "s"), "lead_decel_mps2": ("a", "mps2")}
    MAIN_AXES: ClassVar[tuple[str, str]] = ("ego_speed_kph", "time_headway_s")

    ego_speed_kph: Any = field(default_factory=lambda: Axis(range=[10.0, 60.0, 10.0], values=[7.2, 54.0, 72.0, 90.0, 130.0]))
    time_headway_s: Any = field(default_factory=lambda: Axis(range=[1.0, 2.4, 0.2]))  # [s] free-space gap / speed
    lead_decel_mps2: Any = field(default_factory=lambda: Axis(values=[6.0]))  # [m/s^2] the lead's braking, to a stop

    def check_points(self, points) -> None:
        _positive_points(self, points, self.AXES)

    def scene(self, values, scenario) -> FixedScene:
        speed = values["ego_speed_kph"] / KPH
        duration = LEAD_IN_S + values["time_headway_s"] + speed / values["lead_decel_mps2"] + SETTLE_S
        return FixedScene(_common_speeds(speed, speed), follower_out_of_reach(speed, duration), duration)

    def must_avoid(self, values, scenario) -> bool:
        """R157: an ALKS that keeps at least its minimum time gap must avoid a collision with a
        lead braking at up to 6 m/s^2 (the catalogue's test cases sit on that gap)."""
        return values["time_headway_s"] >= min_time_gap_s(values["ego_speed_kph"]) - 1e-9 and values["lead_decel_mps2"] <= 6.0 + 1e-9


def braking_lead(scene: Scene, gap_m: float, decel_mps2: float):
    """The at-fault role of the braking-lead tests: in the CAV's lane, `gap_m` ahead (free
    space), at its role's speed, braking from `LEAD_IN_S` on at `decel_mps2` (delivered) to a stop."""
    from pipeline.sim.families.lead_brake import braking_in_lane

    brake_mps2 = delivered_brake_command_mps2(decel_mps2, scene.vehicle_params)
    return braking_in_lane(scene, gap_m + VEHICLE_LENGTH_M, brake_mps2, LEAD_IN_S, speed_drop_mps=scene.speeds["at_fault"])


def build_lead_brake(params: R157LeadBrakeParams, scene: Scene) -> dict[str, Vehicle]:
    values = params.selected().values
    gap_m = values["time_headway_s"] * scene.speeds["cav"]
    return {"at_fault": braking_lead(scene, gap_m, values["lead_decel_mps2"]), "lead": out_of_reach_lead(scene, SIDE_LANE["right"])}


register_family(R157CutInParams, build_cut_in)
register_family(R157CutOutParams, build_cut_out)
register_family(R157LeadBrakeParams, build_lead_brake)
