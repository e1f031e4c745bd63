"""`ScenarioRoad`: highway-env's `Road` with the two per-step searches made cheap.

highway-env checks every pair of road users for a collision and, for every IDM driver, walks
every other vehicle to find the one ahead and behind in a lane, each test a call through its
generic lane geometry. With background traffic (12 and more vehicles) those loops dominate a
step. This road gives the same answers from the positions, with scalar math (a scene has 4 to ~14
vehicles, where numpy's per-call cost exceeded the arithmetic: this was numpy arrays until the
scalar loops measured faster):

- `step`: the same spherical pre-check highway-env's `_is_colliding` starts with (centre
  distance against half the diagonals plus the first vehicle's travel in `dt`); only the pairs
  it cannot rule out go through `handle_collisions` (the exact polygon test), in highway-env's
  order. A road edge is tested only by a vehicle whose footprint may reach its line.
- `neighbour_vehicles`: the preceding and following vehicle in a lane by the lane's own
  coordinates, with highway-env's tie rules (ahead: the last of the nearest; behind: the first).

It holds for what `CrashImminentEnv` builds: straight lanes along +x (their local coordinates
are s = x - x_start, lateral = y - y_lane, exactly) on one road segment. The golden trajectories
(`tests/sim/test_golden_trajectories.py`) are byte-identical with and without it.
"""

from __future__ import annotations

import math

from highway_env.road.lane import StraightLane
from highway_env.road.road import Road
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark

from pipeline.sim.copies import copy_instance


PRE_CHECK_SLACK_M = 1e-9
"""[m] added to the pre-check's reach: it may let through a pair the exact test then clears, never
drop one that test would catch (a last-bit difference between hypot implementations)."""


class XLane(StraightLane):
    """A `StraightLane` along +x: its local coordinates by subtraction, s = x - x_start and
    lateral = y - y_start, exactly what `StraightLane`'s dot products with (1, 0) and (-0, 1)
    give, without numpy's per-call cost (every driver asks several times a step: its steering,
    its gap, the end of its lane, whether it is on the road)."""

    def __init__(self, start, end, **kwargs) -> None:
        super().__init__(start, end, **kwargs)
        if not (self.direction[0] == 1.0 and self.direction[1] == 0.0):
            raise ValueError(f"XLane runs along +x, got {start} -> {end}")
        self._x0, self._y0 = float(self.start[0]), float(self.start[1])

    def local_coordinates(self, position) -> tuple[float, float]:
        return float(position[0]) - self._x0, float(position[1]) - self._y0

    def on_lane(self, position, longitudinal: float = None, lateral: float = None, margin: float = 0) -> bool:
        if longitudinal is None or lateral is None:
            longitudinal, lateral = self.local_coordinates(position)
        return abs(lateral) <= self.width / 2 + margin and -self.VEHICLE_LENGTH <= longitudinal < self.length + self.VEHICLE_LENGTH


class ScenarioRoad(Road):
    """A `Road` of straight lanes along +x (see the module docstring)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        for lane in self.network.lanes_list():
            if not (isinstance(lane, StraightLane) and lane.direction[0] == 1.0 and lane.direction[1] == 0.0):
                raise ValueError("ScenarioRoad needs straight lanes along +x")
        if self.neighbour_vehicles_connected_lanes:
            raise ValueError("ScenarioRoad has one road segment: no connected lanes to search")

    def __deepcopy__(self, memo: dict):
        return copy_instance(self, memo)

    def step(self, dt: float) -> None:
        vehicles = self.vehicles
        for vehicle in vehicles:
            vehicle.step(dt)
        # scalar math: a scene has 4 to ~14 vehicles, where numpy's per-call cost exceeds the arithmetic
        state = [(v, float(v.position[0]), float(v.position[1]), v.diagonal / 2, v.speed * dt) for v in vehicles]
        edges = [(o, getattr(o, "clearly_inside", None)) for o in self.objects]  # RoadEdge's pre-test
        for i, (vehicle, x, y, half_diagonal, reach) in enumerate(state):
            for other, x_o, y_o, half_diagonal_o, _ in state[i + 1 :]:
                bound = half_diagonal + half_diagonal_o + reach + PRE_CHECK_SLACK_M
                dx = x - x_o
                if dx > bound or -dx > bound:
                    continue
                if math.hypot(dx, y - y_o) <= bound:
                    vehicle.handle_collisions(other, dt)
            for other, clearly_inside in edges:
                if clearly_inside is None or not clearly_inside(vehicle, y):
                    vehicle.handle_collisions(other, dt)

    def act(self) -> None:
        """Every vehicle decides on the positions of this step (deciding moves nothing): they
        are gathered once for all the drivers' `neighbour_vehicles` searches."""
        self._snapshot = self._users()
        try:
            super().act()
        finally:
            self._snapshot = None

    def _users(self) -> list[tuple[object, float, float]]:
        """(road user, x, y) of the road users other than landmarks, this step's if deciding."""
        snapshot = getattr(self, "_snapshot", None)
        if snapshot is not None:
            return snapshot
        return [
            (v, float(v.position[0]), float(v.position[1])) for v in self.vehicles + self.objects if not isinstance(v, Landmark)
        ]

    def neighbour_vehicles(self, vehicle: Vehicle, lane_index=None):
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        lane = self.network.get_lane(lane_index)
        x0, y0 = float(lane.start[0]), float(lane.start[1])
        half_width = lane.width_at(0) / 2 + 1
        end = lane.length + Vehicle.LENGTH
        s = float(vehicle.position[0]) - x0
        front = rear = None
        s_front, s_rear = math.inf, -math.inf
        for other, x, y in self._users():
            s_v = x - x0
            if other is vehicle or not (abs(y - y0) <= half_width and -Vehicle.LENGTH <= s_v < end):
                continue
            if s <= s_v:
                if s_v <= s_front:  # the nearest ahead; highway-env keeps the last of a tie
                    front, s_front = other, s_v
            elif s_v > s_rear:  # ... and the first of the nearest behind
                rear, s_rear = other, s_v
        return front, rear
