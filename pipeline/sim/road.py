"""`ScenarioRoad`: highway-env's `Road` with the two per-step searches done on arrays.

highway-env checks every pair of road users for a collision and, for every IDM driver, walks
every other vehicle to find the one ahead and behind in a lane, each test a Python call. With
background traffic (12 and more vehicles) those loops dominate a step. This road gives the same
answers from numpy arrays of the positions:

- `step`: the same spherical pre-check highway-env's `_is_colliding` starts with (centre
  distance against half the diagonals plus the first vehicle's travel in `dt`), for all pairs at
  once; only the pairs it cannot rule out go through `handle_collisions` (the exact polygon test),
  in highway-env's order. A road edge is tested only by a vehicle within reach of its line.
- `neighbour_vehicles`: the preceding and following vehicle in a lane by the lane's own
  coordinates, with highway-env's tie rules (ahead: the last of the nearest; behind: the first).

It holds for what `CrashImminentEnv` builds: straight lanes along +x (their local coordinates
are s = x - x_start, lateral = y - y_lane, exactly) on one road segment. The golden trajectories
(`tests/sim/test_golden_trajectories.py`) are byte-identical with and without it.
"""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import StraightLane
from highway_env.road.road import Road
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark


class ScenarioRoad(Road):
    """A `Road` of straight lanes along +x (see the module docstring)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        for lane in self.network.lanes_list():
            if not (isinstance(lane, StraightLane) and lane.direction[0] == 1.0 and lane.direction[1] == 0.0):
                raise ValueError("ScenarioRoad needs straight lanes along +x")
        if self.neighbour_vehicles_connected_lanes:
            raise ValueError("ScenarioRoad has one road segment: no connected lanes to search")

    def step(self, dt: float) -> None:
        vehicles = self.vehicles
        for vehicle in vehicles:
            vehicle.step(dt)
        n = len(vehicles)
        if n == 0:
            return
        position = np.array([v.position for v in vehicles])
        half_diagonal = np.array([v.diagonal for v in vehicles]) / 2
        reach = np.array([v.speed for v in vehicles]) * dt
        distance = np.hypot(position[:, None, 0] - position[None, :, 0], position[:, None, 1] - position[None, :, 1])
        near = distance <= half_diagonal[:, None] + half_diagonal[None, :] + reach[:, None]
        edges = [(o, getattr(o, "line_y_m", None)) for o in self.objects]
        for i, vehicle in enumerate(vehicles):
            for j in np.flatnonzero(near[i, i + 1 :]) + i + 1:
                vehicle.handle_collisions(vehicles[j], dt)
            for other, line_y in edges:
                # a road edge is touched only by a footprint reaching its line: |y - line| <= half diagonal
                if line_y is None or abs(position[i, 1] - line_y) <= half_diagonal[i] + 1.0:
                    vehicle.handle_collisions(other, dt)

    def act(self) -> None:
        """Every vehicle decides on the positions of this step (deciding moves nothing): they
        are gathered once for all the drivers' `neighbour_vehicles` searches."""
        users = [v for v in self.vehicles + self.objects if not isinstance(v, Landmark)]
        self._snapshot = (users, np.array([v.position for v in users]).reshape(-1, 2))
        try:
            super().act()
        finally:
            self._snapshot = None

    def _users(self):
        """(road users other than landmarks, their positions (N, 2)), this step's if deciding."""
        snapshot = getattr(self, "_snapshot", None)
        if snapshot is not None:
            return snapshot
        users = [v for v in self.vehicles + self.objects if not isinstance(v, Landmark)]
        return users, np.array([v.position for v in users]).reshape(-1, 2)

    def neighbour_vehicles(self, vehicle: Vehicle, lane_index=None):
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        lane = self.network.get_lane(lane_index)
        candidates, position = self._users()
        x0, y0 = lane.start
        s = vehicle.position[0] - x0
        s_v = position[:, 0] - x0
        on_lane = (np.abs(position[:, 1] - y0) <= lane.width_at(0) / 2 + 1) & (-Vehicle.LENGTH <= s_v) & (s_v < lane.length + Vehicle.LENGTH)
        on_lane &= np.array([v is not vehicle for v in candidates], dtype=bool)
        ahead = np.flatnonzero(on_lane & (s <= s_v))
        behind = np.flatnonzero(on_lane & (s_v < s))
        front = rear = None
        if len(ahead):
            nearest = s_v[ahead].min()
            front = candidates[ahead[s_v[ahead] == nearest][-1]]  # highway-env keeps the last of a tie
        if len(behind):
            nearest = s_v[behind].max()
            rear = candidates[behind[s_v[behind] == nearest][0]]  # ... and the first behind
        return front, rear
