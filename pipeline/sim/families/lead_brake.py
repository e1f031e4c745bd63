"""`lead_brake`: the HDV ahead of the CAV in its lane brakes hard, up to the tyres' limit, with
the late follower behind: the rear-end squeeze from both sides. An HDV in one adjacent lane
(drawn per episode) rides near the CAV, so only the other side is a clean escape."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, ClassVar

from pipeline.checks import RANGED, at_least
from pipeline.sim.families.registry import register_family
from pipeline.sim.families.base import FamilyParams, Ranged, RangedFinite, RangedNonNegative, RangedPositive, Scene, between

if TYPE_CHECKING:
    from highway_env.vehicle.kinematics import Vehicle


@dataclass
class LeadBrakeParams(FamilyParams):
    """The braking HDV ahead (role `at_fault`) and the adjacent HDV (role `lead`).

    Default ranges: 14-20 m ahead centre to centre (a 0.4-0.8 s bumper gap at 20 m/s), it
    brakes at 6-9 m/s^2 (dry asphalt allows ~10.3) from 0.2-0.8 s on until it has shed 8-14
    m/s; the adjacent HDV is -4..4 m from the CAV, within 1 m/s of its nominal speed."""

    FAMILY: ClassVar[str] = "lead_brake"

    at_fault_ahead_m: Annotated[Ranged, RANGED, at_least(6.0, "a vehicle length plus 1 m (6 m)")] = between(14.0, 20.0)  # [m] braking HDV ahead of the CAV, CAV's lane
    brake_mps2: RangedPositive = between(6.0, 9.0)  # [m/s^2] its braking (the tyres cap it at mu g)
    brake_start_s: RangedNonNegative = between(0.2, 0.8)  # [s] when it starts braking
    speed_drop_mps: RangedNonNegative = between(8.0, 14.0)  # [m/s] it brakes until it has shed this much speed
    side_ahead_m: RangedFinite = between(-4.0, 4.0)  # [m] the adjacent HDV ahead of the CAV (negative: behind)
    side_speed_delta_mps: RangedFinite = between(-1.0, 1.0)  # [m/s] its speed relative to its role's speed



def braking_in_lane(scene: Scene, ahead_m: float, brake_mps2: float, brake_after_s: float, speed_drop_mps: float) -> Vehicle:
    """The at-fault role braking in the CAV's lane: `ahead_m` ahead (centre to centre) at its
    role's speed, braking at `brake_mps2` from `brake_after_s` on until it has shed
    `speed_drop_mps`."""
    from pipeline.sim.vehicles import AtFaultVehicle  # highway-env: only when a scene is built

    lane_y = scene.lane_y_m(scene.cav_lane)
    return AtFaultVehicle(  # a "lane change" to its own lane: it only brakes
        scene.road,
        [ahead_m, lane_y],
        0.0,
        scene.speeds["at_fault"],
        params=scene.vehicle_params,
        target_y_m=lane_y,
        lane_change_start_s=0.0,
        lane_change_duration_s=1.0,
        brake_mps2=brake_mps2,
        brake_after_s=brake_after_s,
        speed_drop_mps=speed_drop_mps,
    )


def build(params: LeadBrakeParams, scene: Scene) -> dict[str, Vehicle]:
    from pipeline.sim.vehicles import LeadVehicle  # highway-env: only when a scene is built

    never_stops = min(params.speed_drop_mps, scene.speeds["at_fault"] - 1.0)  # never to a stop: it drives on slowly
    braking = braking_in_lane(scene, params.at_fault_ahead_m, params.brake_mps2, params.brake_start_s, never_stops)
    lane = scene.draw_adjacent_lane("lead_brake.side_lane")
    side = LeadVehicle(
        scene.road,
        [params.side_ahead_m, scene.lane_y_m(lane)],
        0.0,
        max(scene.speeds["lead"] + params.side_speed_delta_mps, 0.0),
        params=scene.vehicle_params,
    )
    return {"at_fault": braking, "lead": side}


register_family(LeadBrakeParams, build)
