"""The four road users of the scenario and the road edges, as highway-env objects.

Every vehicle moves by the same friction-limited single-track model (`pipeline.sim.dynamics`,
which replaces highway-env's kinematic `Vehicle.step`): behaviours only choose a front-wheel
angle and an acceleration target, and the actuators and tyres decide what actually happens, so
a lane change or a braking the tyres cannot deliver does not happen. Collisions are
highway-env's separating-axis test (`RoadObject.handle_collisions`), after a scalar pre-test that clears
clearly separated pairs (`clearly_apart`). Behaviours:

- `CAV`: the ego vehicle, driven by the environment's discrete pedal/steering actions.
- `AtFaultVehicle`: the HDV that makes a scripted aggressive lane change into the CAV's lane
  (`CatalogueLaneChanger`: the same, tuned for a regulation test's lane changes up to 36 m/s).
- `LeadVehicle`: the slower HDV the at-fault one overtakes (IDM, no lane changes).
- `FollowerVehicle`: a tailgating IDM driver whose reaction is delayed.
- `ParkedVehicle`: a stationary vehicle (the obstacle of the regulation's cut-out test).
- `TrafficVehicle`: background traffic, highway-env's IDM with MOBIL lane changes.
- `RoadEdge`: a static, solid object along each outer lane line.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from highway_env import utils
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark

from pipeline.sim.copies import copy_instance
from pipeline.sim.dynamics import SingleTrack, VehicleParams

ROLES = ("cav", "at_fault", "lead", "follower")
"""The scenario's vehicles, in their id order (`vehicle_id` 0-3); background traffic follows."""

TRAFFIC = "traffic"
"""The role of every background vehicle (`scenario.traffic_vehicles`, ids 4, 5, ...)."""

COLORS = {  # RGB, as in the paper's Figure 2
    "cav": (220, 30, 30),
    "at_fault": (240, 200, 20),
    "lead": (140, 140, 140),
    "follower": (40, 90, 220),
    TRAFFIC: (60, 170, 90),
}

ROAD_EDGE = "road_edge"


EDGE_SLACK_M = 1e-9
"""[m] how clearly `RoadEdge.clearly_inside` must find a footprint inside the line (far above
the last-bit difference between `math` and numpy's sine and cosine)."""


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

    def __deepcopy__(self, memo: dict):
        return copy_instance(self, memo)

    def touches(self, vehicle: Vehicle) -> bool:
        half_extent_y = 0.5 * (
            abs(vehicle.LENGTH * np.sin(vehicle.heading)) + abs(vehicle.WIDTH * np.cos(vehicle.heading))
        )
        outer_y = vehicle.position[1] + self.side * half_extent_y
        return bool(self.side * (outer_y - self.line_y_m) >= 0)

    def clearly_inside(self, vehicle: Vehicle, y: float) -> bool:
        """`touches`' test in scalar math, with `EDGE_SLACK_M` to spare: True only when the
        footprint (at `y`, the vehicle's heading) stays clearly inside the line, so `touches` is
        false and `ScenarioRoad.step` skips the collision handling."""
        heading = vehicle.heading
        half_extent_y = 0.5 * (abs(vehicle.LENGTH * math.sin(heading)) + abs(vehicle.WIDTH * math.cos(heading)))
        return self.side * (y + self.side * half_extent_y - self.line_y_m) < -EDGE_SLACK_M


_NO_IMPACT = np.zeros(2)

APART_MARGIN_M = 1e-6
"""How clearly `clearly_apart` must find two footprints separated: far above the rounding of
its own arithmetic and of highway-env's, so that it never contradicts highway-env's test."""


def clearly_apart(a, b, dt: float) -> bool:
    """Whether a separating axis of the two footprints (rectangles at their headings) keeps them
    more than APART_MARGIN_M apart now and after `dt` of relative motion, in scalar `math`.

    highway-env's separating-axis test (`utils.are_polygons_intersecting`, numpy on 5-point
    polygons) tests the same four axes, so when this holds it returns "neither intersecting nor
    will intersect" and the collision handling does nothing; only the pairs this cannot clear
    go through it. Near pairs (an HDV in the next lane, the follower) are most steps' pairs.
    """
    (ax, ay), (bx, by) = a.position, b.position
    (avx, avy), (bvx, bvy) = a.velocity, b.velocity
    dx, dy = (avx - bvx) * dt, (avy - bvy) * dt  # a's displacement relative to b
    ca, sa, cb, sb = math.cos(a.heading), math.sin(a.heading), math.cos(b.heading), math.sin(b.heading)
    for nx, ny in ((ca, sa), (-sa, ca), (cb, sb), (-sb, cb)):
        ra = 0.5 * (abs(a.LENGTH * (ca * nx + sa * ny)) + abs(a.WIDTH * (ca * ny - sa * nx)))
        rb = 0.5 * (abs(b.LENGTH * (cb * nx + sb * ny)) + abs(b.WIDTH * (cb * ny - sb * nx)))
        pa, pb = ax * nx + ay * ny, bx * nx + by * ny
        min_a, max_a, min_b, max_b = pa - ra, pa + ra, pb - rb, pb + rb
        if _interval_gap(min_a, max_a, min_b, max_b) <= APART_MARGIN_M:
            continue
        sweep = dx * nx + dy * ny
        if sweep < 0:
            min_a += sweep
        else:
            max_a += sweep
        if _interval_gap(min_a, max_a, min_b, max_b) > APART_MARGIN_M:
            return True
    return False


def _interval_gap(min_a: float, max_a: float, min_b: float, max_b: float) -> float:
    """Distance between [min_a, max_a] and [min_b, max_b], negative if they overlap (highway-env's
    `interval_distance`)."""
    return min_b - max_a if min_a < min_b else min_a - max_b


class _ScenarioVehicle:
    """Mixin: a role, a colour, the fast road-edge test, a record of what was hit first, and
    the single-track dynamics in place of highway-env's kinematic step.

    `self.action` holds targets: 'steering' a front-wheel angle [rad], 'acceleration' [m/s^2].
    `position`, `heading` (body yaw) and `speed` (of the CoG) mirror the dynamic state after
    every step, so highway-env's lanes, IDM and collision checks read the true motion;
    `velocity` includes the side slip.
    """

    role: str = ""

    def __deepcopy__(self, memo: dict):  # env copies (the escape search, the oracle): see pipeline.sim.copies
        return copy_instance(self, memo)

    def _init_scenario(self, role: str, params: VehicleParams) -> None:
        self.role = role
        self.color = COLORS[role]
        self.collided_with: str | None = None
        self.dynamics = SingleTrack(params, self.position[0], self.position[1], self.heading, self.speed)

    @property
    def velocity(self) -> np.ndarray:
        return np.array(self.dynamics.velocity)

    def step(self, dt: float) -> None:
        """Advance the dynamics by dt [s]; a crashed vehicle straightens its wheel and brakes."""
        if self.crashed:
            steering, accel = 0.0, -self.dynamics.p.max_decel_mps2
        else:
            steering, accel = float(self.action["steering"]), float(self.action["acceleration"])
        car = self.dynamics
        car.step(steering, accel, dt)
        if self.impact is not None:
            car.x += self.impact[0]
            car.y += self.impact[1]
            self.crashed = True
            self.impact = None
        self.position = np.array([car.x, car.y])
        self.heading = car.psi
        self.speed = car.v
        self.on_state_update()

    def on_state_update(self) -> None:
        """The current lane, from y alone: the road is straight lanes along x, lane i centred
        at y = i * width (highway-env's generic closest-lane search costs ~70 us a call)."""
        if self.road is None:
            return
        lanes = self.road.network.graph["a"]["b"]
        index = int(round(self.position[1] / lanes[0].width_at(0)))
        index = min(max(index, 0), len(lanes) - 1)
        self.lane_index = ("a", "b", index)
        self.lane = lanes[index]

    def _is_colliding(self, other, dt):
        if isinstance(other, RoadEdge):
            return other.touches(self), False, _NO_IMPACT
        if clearly_apart(self, other, dt):
            return False, False, _NO_IMPACT
        return super()._is_colliding(other, dt)

    def handle_collisions(self, other, dt: float = 0) -> None:
        super().handle_collisions(other, dt)
        if self.collided_with is None and (self.crashed or self.impact is not None):
            self.collided_with = getattr(other, "role", type(other).__name__)
        if getattr(other, "collided_with", "") is None and (other.crashed or other.impact is not None):
            other.collided_with = self.role


class CAV(_ScenarioVehicle, Vehicle):
    """The ego connected automated vehicle: accepts {'acceleration', 'steering'} targets."""

    def __init__(self, road, position, heading: float, speed: float, *, params: VehicleParams):
        super().__init__(road, position, heading, speed)
        self._init_scenario("cav", params)


class AtFaultVehicle(_ScenarioVehicle, ControlledVehicle):
    """Drives straight, then at `lane_change_start_s` changes into the CAV's lane without
    checking it: its lateral position follows a cosine profile from its lane centre to
    `target_y_m` over `lane_change_duration_s` (peak lateral speed pi/2 * 4 m / duration, peak
    lateral acceleration pi^2/2 * 4 m / duration^2), tracked by a lateral-acceleration
    controller through its own tyres. In the cut_in family it then brakes at `brake_mps2`
    until it has shed `speed_drop_mps`, and drives on."""

    KP_LATERAL = 2.5**2  # [1/s^2] lateral position error -> lateral acceleration
    KD_LATERAL = 2 * 2.5  # [1/s] lateral speed error -> lateral acceleration (critically damped)

    def __init__(
        self,
        road,
        position,
        heading: float,
        speed: float,
        *,
        params: VehicleParams,
        target_y_m: float,
        lane_change_start_s: float,
        lane_change_duration_s: float,
        brake_mps2: float = 0.0,
        brake_after_s: float = 0.0,
        speed_drop_mps: float = 0.0,
    ):
        super().__init__(road, position, heading, speed, target_speed=speed)
        self._init_scenario("at_fault", params)
        self.start_y_m = float(position[1])
        self.target_y_m = target_y_m
        self.lane_change_start_s = lane_change_start_s
        self.lane_change_duration_s = lane_change_duration_s
        self.brake_mps2 = brake_mps2
        self.brake_start_s = lane_change_start_s + brake_after_s
        self.brake_until_mps = speed - speed_drop_mps
        self.timer_s = 0.0

    def lateral_reference(self, t_s: float) -> tuple[float, float, float]:
        """(y [m], dy/dt [m/s], d2y/dt2 [m/s^2]) of the scripted lane change at time t_s."""
        tau = min(max((t_s - self.lane_change_start_s) / self.lane_change_duration_s, 0.0), 1.0)
        dy = self.target_y_m - self.start_y_m
        y = self.start_y_m + dy * (1 - math.cos(math.pi * tau)) / 2
        if not 0 < tau < 1:
            return y, 0.0, 0.0
        rate = math.pi / self.lane_change_duration_s  # [rad/s]
        return y, dy * rate / 2 * math.sin(math.pi * tau), dy * rate**2 / 2 * math.cos(math.pi * tau)

    def act(self, action=None) -> None:
        car = self.dynamics
        y_ref, vy_ref, ay_ref = self.lateral_reference(self.timer_s)
        vx, vy = car.velocity
        ay_command = ay_ref + self.KD_LATERAL * (vy_ref - vy) + self.KP_LATERAL * (y_ref - car.y)
        course_rate = ay_command / utils.not_zero(vx)  # [rad/s] of the velocity direction
        # the BMW tyres' cornering stiffness is proportional to load: neutral steer, r = v * delta / l
        steering = course_rate * car.p.wheelbase_m / utils.not_zero(car.v)
        accel = 0.0
        if self.brake_mps2 > 0 and self.timer_s >= self.brake_start_s and self.speed > self.brake_until_mps:
            accel = -self.brake_mps2
        Vehicle.act(self, {"steering": float(steering), "acceleration": accel})

    def step(self, dt: float) -> None:
        self.timer_s += dt
        super().step(dt)


class CatalogueLaneChanger(AtFaultVehicle):
    """The scripted lane change of a regulation test's vehicle (`pipeline.sim.families.r157`):
    `AtFaultVehicle`'s, with its tracking gains lowered (natural frequency 2.0 instead of 2.5
    rad/s) so that a 3 m/s lateral-speed lane change at 33 m/s stays stable instead of
    overshooting into a spin (the stochastic families' drivers keep theirs)."""

    KP_LATERAL = 2.0**2
    KD_LATERAL = 2 * 2.0


def _clip(x: float, low: float, high: float) -> float:
    """`np.clip` of one float (the same value; numpy's call costs ~4 us, ten times the rest)."""
    return low if x < low else high if x > high else x


class _LaneKeepingIDM:
    """Mixin before `IDMVehicle`: its `act`, `acceleration`, `desired_gap` and
    `ControlledVehicle`'s `steering_control`, the same arithmetic in the same order with each
    `np.clip`, `np.power` and `np.dot` of single floats done in scalar math. They run for every
    IDM driver every step (seven clips each: a seventh of a step with background traffic).
    `tests/sim/test_traffic.py` checks the commands against highway-env's own methods, step
    by step."""

    def act(self, action=None) -> None:
        if self.crashed:
            return
        self.follow_road()
        if self.enable_lane_change:
            self.change_lane_policy()
        steering = _clip(self.steering_control(self.target_lane_index), -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE)
        front, rear = self.road.neighbour_vehicles(self, self.lane_index)
        accel = self.acceleration(ego_vehicle=self, front_vehicle=front, rear_vehicle=rear)
        if self.lane_index != self.target_lane_index:  # changing lane: mind both lanes
            front, rear = self.road.neighbour_vehicles(self, self.target_lane_index)
            accel = min(accel, self.acceleration(ego_vehicle=self, front_vehicle=front, rear_vehicle=rear))
        Vehicle.act(self, {"steering": steering, "acceleration": _clip(accel, -self.ACC_MAX, self.ACC_MAX)})

    def steering_control(self, target_lane_index) -> float:
        lane = self.road.network.get_lane(target_lane_index)
        s, lateral = lane.local_coordinates(self.position)
        future_heading = lane.heading_at(s + self.speed * self.TAU_PURSUIT)
        lateral_speed_command = -self.KP_LATERAL * lateral
        heading_command = np.arcsin(_clip(lateral_speed_command / utils.not_zero(self.speed), -1, 1))
        heading_ref = future_heading + _clip(heading_command, -np.pi / 4, np.pi / 4)
        heading_rate_command = self.KP_HEADING * utils.wrap_to_pi(heading_ref - self.heading)
        slip_angle = np.arcsin(_clip(self.LENGTH / 2 / utils.not_zero(self.speed) * heading_rate_command, -1, 1))
        steering = np.arctan(2 * np.tan(slip_angle))
        return float(_clip(steering, -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE))

    def acceleration(self, ego_vehicle, front_vehicle=None, rear_vehicle=None) -> float:
        if not ego_vehicle or not isinstance(ego_vehicle, Vehicle):
            return 0
        target_speed = getattr(ego_vehicle, "target_speed", 0)
        if ego_vehicle.lane and ego_vehicle.lane.speed_limit is not None:
            target_speed = _clip(target_speed, 0, ego_vehicle.lane.speed_limit)
        accel = self.COMFORT_ACC_MAX * (1 - (max(ego_vehicle.speed, 0) / abs(utils.not_zero(target_speed))) ** self.DELTA)
        if front_vehicle:
            gap = ego_vehicle.lane_distance_to(front_vehicle)
            ratio = self.desired_gap(ego_vehicle, front_vehicle) / utils.not_zero(gap)
            accel -= self.COMFORT_ACC_MAX * (ratio * ratio)
        return accel

    def desired_gap(self, ego_vehicle, front_vehicle=None, projected: bool = True) -> float:
        if not projected:
            dv = ego_vehicle.speed - front_vehicle.speed
        else:  # the relative velocity along the ego's heading (highway-env's np.dot of 2-vectors)
            (ego_vx, ego_vy), (front_vx, front_vy) = _velocity(ego_vehicle), _velocity(front_vehicle)
            heading = ego_vehicle.heading
            dv = (ego_vx - front_vx) * math.cos(heading) + (ego_vy - front_vy) * math.sin(heading)
        ab = -self.COMFORT_ACC_MAX * self.COMFORT_ACC_MIN
        return self.DISTANCE_WANTED + ego_vehicle.speed * self.TIME_WANTED + ego_vehicle.speed * dv / (2 * math.sqrt(ab))


def _velocity(vehicle) -> tuple[float, float]:
    """(vx, vy) [m/s]: a scenario vehicle's from its dynamics, without building an array."""
    dynamics = getattr(vehicle, "dynamics", None)
    if dynamics is not None:
        return dynamics.velocity
    vx, vy = vehicle.velocity
    return float(vx), float(vy)


class LeadVehicle(_ScenarioVehicle, _LaneKeepingIDM, IDMVehicle):
    """The slower HDV ahead of the at-fault one: IDM at its initial speed, keeps its lane."""

    def __init__(self, road, position, heading: float, speed: float, *, params: VehicleParams):
        super().__init__(road, position, heading, speed, target_speed=speed, enable_lane_change=False)
        self._init_scenario("lead", params)


class ParkedVehicle(_ScenarioVehicle, Vehicle):
    """A stationary vehicle in a lane (role `lead`: the obstacle a cut-out reveals): holds its
    brake, never moves."""

    def __init__(self, road, position, *, params: VehicleParams):
        super().__init__(road, position, 0.0, 0.0)
        self._init_scenario("lead", params)

    def act(self, action=None) -> None:
        Vehicle.act(self, {"steering": 0.0, "acceleration": -self.dynamics.p.max_decel_mps2})


class FollowerVehicle(_ScenarioVehicle, _LaneKeepingIDM, IDMVehicle):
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
        params: VehicleParams,
        delay_steps: int,
        time_headway_s: float,
        min_gap_m: float,
    ):
        super().__init__(road, position, heading, speed, target_speed=speed, enable_lane_change=False)
        self._init_scenario("follower", params)
        self.TIME_WANTED = time_headway_s
        self.DISTANCE_WANTED = min_gap_m + self.LENGTH  # IDM measures the gap centre to centre
        self._pending = deque([0.0] * delay_steps)

    def act(self, action=None) -> None:
        super().act()
        if self.crashed:
            return
        self._pending.append(self.action["acceleration"])
        self.action["acceleration"] = self._pending.popleft()


class TrafficVehicle(_ScenarioVehicle, _LaneKeepingIDM, IDMVehicle):
    """A background driver: highway-env's IDM car following with MOBIL lane changes, at its own
    desired speed, time headway, IDM exponent and politeness (drawn per vehicle by the env). It
    follows, brakes for and changes lanes around every vehicle, the CAV included; its wheel
    follows the target lane through `steering_control` below (a comfortable lane change the
    tyres can deliver)."""

    LANE_OMEGA_RADPS = 1.0  # [rad/s] natural frequency of the lateral tracking (critically damped)
    MAX_LATERAL_ACCEL_MPS2 = 2.0  # [m/s^2] a comfortable lane change (about 5 s lane to lane)

    def __init__(
        self,
        road,
        position,
        heading: float,
        speed: float,
        *,
        params: VehicleParams,
        time_headway_s: float,
        politeness: float,
        delta: float,
    ):
        super().__init__(road, position, heading, speed, target_speed=speed, enable_lane_change=True)
        self._init_scenario(TRAFFIC, params)
        self.TIME_WANTED = time_headway_s
        self.POLITENESS = politeness
        self.DELTA = delta

    def steering_control(self, target_lane_index) -> float:
        """Lane keeping and MOBIL's lane changes through the tyres: a lateral-acceleration command
        (critically damped on the lateral offset and speed, capped at MAX_LATERAL_ACCEL_MPS2),
        turned into a wheel angle like `AtFaultVehicle`'s. highway-env's heading controller
        asks for up to 0.34 rad of heading at 20 m/s, which the friction-limited car turns
        into a spin once it brakes mid-change."""
        car = self.dynamics
        lateral = car.y - self.road.network.get_lane(target_lane_index).start[1]  # straight lanes along +x
        vx, vy = car.velocity
        omega = self.LANE_OMEGA_RADPS
        ay = _clip(-omega * omega * lateral - 2.0 * omega * vy, -self.MAX_LATERAL_ACCEL_MPS2, self.MAX_LATERAL_ACCEL_MPS2)
        course_rate = ay / utils.not_zero(vx)  # [rad/s] of the velocity direction
        return course_rate * car.p.wheelbase_m / utils.not_zero(car.v)

    def step(self, dt: float) -> None:
        # IDMVehicle.step advances the timer MOBIL decides on (every LANE_CHANGE_DELAY s), but
        # `_ScenarioVehicle.step` replaces it: without this, background traffic never changes lane
        self.timer += dt
        super().step(dt)
