"""The four road users of the scenario and the road edges, as highway-env objects.

Dynamics are highway-env's kinematic bicycle (`Vehicle.step`) and collisions its
separating-axis test (`RoadObject.handle_collisions`); this module only adds behaviour:

- `CAV`: the ego vehicle, driven by the environment's discrete pedal/steering actions.
- `AtFaultVehicle`: the HDV that makes a scripted aggressive lane change into the CAV's lane.
- `LeadVehicle`: the slower HDV the at-fault one overtakes (IDM, no lane changes).
- `FollowerVehicle`: a tailgating IDM driver whose reaction is delayed.
- `RoadEdge`: a static, solid object along each outer lane line.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from highway_env import utils
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark

ROLES = ("cav", "at_fault", "lead", "follower")
"""Vehicle roles, in the row order of the observation."""

COLORS = {  # RGB, as in the paper's Figure 2
    "cav": (220, 30, 30),
    "at_fault": (240, 200, 20),
    "lead": (140, 140, 140),
    "follower": (40, 90, 220),
}

ROAD_EDGE = "road_edge"


class RoadEdge(Landmark):
    """A solid strip along an outer lane line; touching or crossing it is a crash.

    It is a `Landmark` so that IDM drivers never take it for a vehicle ahead, made solid so
    that highway-env's collision handling marks whoever touches it as crashed. The road is
    straight along x, so the overlap test is exact and cheap: a vehicle crosses the line
    when its footprint's extent along y reaches past it.
    """

    WIDTH = 1.0  # [m]

    def __init__(self, road, line_y_m: float, side: int, length_m: float, start_x_m: float):
        """`side` is -1 for the edge at the low-y side of the road, +1 for the high-y side."""
        self.LENGTH = length_m
        centre = (start_x_m + length_m / 2, line_y_m + side * self.WIDTH / 2)
        super().__init__(road, centre, heading=0.0, speed=0.0)
        self.solid = True
        self.role = ROAD_EDGE
        self.line_y_m = line_y_m
        self.side = side

    def touches(self, vehicle: Vehicle) -> bool:
        half_extent_y = 0.5 * (
            abs(vehicle.LENGTH * np.sin(vehicle.heading)) + abs(vehicle.WIDTH * np.cos(vehicle.heading))
        )
        outer_y = vehicle.position[1] + self.side * half_extent_y
        return bool(self.side * (outer_y - self.line_y_m) >= 0)


_NO_IMPACT = np.zeros(2)


class _ScenarioVehicle:
    """Mixin: a role, a colour, the fast road-edge test, and a record of what was hit first."""

    role: str = ""

    def _init_scenario(self, role: str) -> None:
        self.role = role
        self.color = COLORS[role]
        self.collided_with: str | None = None

    def _is_colliding(self, other, dt):
        if isinstance(other, RoadEdge):
            return other.touches(self), False, _NO_IMPACT
        return super()._is_colliding(other, dt)

    def handle_collisions(self, other, dt: float = 0) -> None:
        super().handle_collisions(other, dt)
        if self.collided_with is None and (self.crashed or self.impact is not None):
            self.collided_with = getattr(other, "role", type(other).__name__)
        if getattr(other, "collided_with", "") is None and (other.crashed or other.impact is not None):
            other.collided_with = self.role


class CAV(_ScenarioVehicle, Vehicle):
    """The ego connected automated vehicle: accepts {'acceleration', 'steering'} commands."""

    def __init__(self, road, position, heading: float = 0.0, speed: float = 0.0):
        super().__init__(road, position, heading, speed)
        self._init_scenario("cav")


class AtFaultVehicle(_ScenarioVehicle, ControlledVehicle):
    """Drives straight, then at `lane_change_start_s` changes into the CAV's lane without
    checking it: its lateral position follows a cosine profile from its lane centre to
    `target_y_m` over `lane_change_duration_s` (peak lateral speed pi/2 * 4 m / duration),
    tracked by highway-env's heading-to-steering chain. In the cut_in family it then brakes
    at `brake_mps2` until it has shed `speed_drop_mps`, and drives on."""

    KP_LATERAL = 1 / 0.3  # [1/s] correction of the lateral error to the profile

    def __init__(
        self,
        road,
        position,
        heading: float,
        speed: float,
        *,
        target_y_m: float,
        lane_change_start_s: float,
        lane_change_duration_s: float,
        brake_mps2: float = 0.0,
        brake_after_s: float = 0.0,
        speed_drop_mps: float = 0.0,
    ):
        super().__init__(road, position, heading, speed, target_speed=speed)
        self._init_scenario("at_fault")
        self.start_y_m = float(position[1])
        self.target_y_m = target_y_m
        self.lane_change_start_s = lane_change_start_s
        self.lane_change_duration_s = lane_change_duration_s
        self.brake_mps2 = brake_mps2
        self.brake_start_s = lane_change_start_s + brake_after_s
        self.brake_until_mps = speed - speed_drop_mps
        self.timer_s = 0.0

    def lateral_reference(self, t_s: float) -> tuple[float, float]:
        """(y [m], dy/dt [m/s]) of the scripted lane change at time t_s."""
        tau = np.clip((t_s - self.lane_change_start_s) / self.lane_change_duration_s, 0.0, 1.0)
        dy = self.target_y_m - self.start_y_m
        y = self.start_y_m + dy * (1 - np.cos(np.pi * tau)) / 2
        vy = dy * np.pi / (2 * self.lane_change_duration_s) * np.sin(np.pi * tau) if 0 < tau < 1 else 0.0
        return float(y), float(vy)

    def act(self, action=None) -> None:
        y_ref, vy_ref = self.lateral_reference(self.timer_s)
        lateral_speed_command = vy_ref + self.KP_LATERAL * (y_ref - self.position[1])
        heading_ref = np.arcsin(np.clip(lateral_speed_command / utils.not_zero(self.speed), -1, 1))
        heading_rate_command = self.KP_HEADING * utils.wrap_to_pi(heading_ref - self.heading)
        slip_angle = np.arcsin(np.clip(self.LENGTH / 2 / utils.not_zero(self.speed) * heading_rate_command, -1, 1))
        steering = float(np.clip(np.arctan(2 * np.tan(slip_angle)), -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE))
        accel = 0.0
        if self.brake_mps2 > 0 and self.timer_s >= self.brake_start_s and self.speed > self.brake_until_mps:
            accel = -self.brake_mps2
        Vehicle.act(self, {"steering": steering, "acceleration": accel})

    def step(self, dt: float) -> None:
        self.timer_s += dt
        super().step(dt)


class LeadVehicle(_ScenarioVehicle, IDMVehicle):
    """The slower HDV ahead of the at-fault one: IDM at its initial speed, keeps its lane."""

    def __init__(self, road, position, heading: float, speed: float):
        super().__init__(road, position, heading, speed, target_speed=speed, enable_lane_change=False)
        self._init_scenario("lead")


class FollowerVehicle(_ScenarioVehicle, IDMVehicle):
    """A tailgating human behind the CAV: IDM with a short headway, applied `delay_steps`
    decisions late (the acceleration it computes now is executed `reaction_delay_s` later;
    until then it holds its speed). Braking hard in front of it means being rear-ended."""

    def __init__(
        self,
        road,
        position,
        heading: float,
        speed: float,
        *,
        delay_steps: int,
        time_headway_s: float,
        min_gap_m: float,
    ):
        super().__init__(road, position, heading, speed, target_speed=speed, enable_lane_change=False)
        self._init_scenario("follower")
        self.TIME_WANTED = time_headway_s
        self.DISTANCE_WANTED = min_gap_m + self.LENGTH  # IDM measures the gap centre to centre
        self._pending = deque([0.0] * delay_steps)

    def act(self, action=None) -> None:
        super().act()
        if self.crashed:
            return
        self._pending.append(self.action["acceleration"])
        self.action["acceleration"] = self._pending.popleft()
