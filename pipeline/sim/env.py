"""`CrashImminent-v0`: a CAV beside an HDV that is about to change lane into it.

Built on highway-env's `AbstractEnv`: its straight-road network, vehicles and collision
checks. What this module adds is the scenario (the road, the CAV and the follower here; the
other HDVs placed by the episode's family, `pipeline.sim.families`),
friction-limited single-track dynamics for every vehicle (`pipeline.sim.dynamics`), the
paper's discrete pedal/steering action logic, and a numpy observation (highway-env's
Kinematics observation builds a pandas DataFrame every step).

Coordinates: x along the road [m], y across it [m], y grows towards the right-hand lanes
(highway-env's screen convention); lane 0 is the leftmost. Steering left is negative.
"""

from __future__ import annotations


import numpy as np
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.action import ActionType
from highway_env.envs.common.observation import ObservationType
from highway_env.road.lane import LineType
from highway_env.road.road import Road, RoadNetwork

from pipeline.sim.actions import ControlState, N_ACTIONS, actuator_targets, apply_action
from pipeline.errors import ConfigError
from pipeline.sim.config import ScenarioConfig
from pipeline.sim.dynamics import VehicleParams
from pipeline.sim.families import FAMILIES, FAMILY_ROLES, Scene, draw_family
from pipeline.sim.features import CONTROL_FEATURES, OBS_FEATURES, STATE_FEATURES  # noqa: F401 - re-exported
from pipeline.sim.copies import copy_instance
from pipeline.sim.road import ScenarioRoad, XLane
from pipeline.sim.vehicles import CAV, ROAD_EDGE, ROLES, FollowerVehicle, RoadEdge, TrafficVehicle


SIMULATION_HZ = 20  # the paper's 0.05 s step, for both simulation and policy
DT_S = 1.0 / SIMULATION_HZ
N_LANES = 3
CAV_LANE = 1  # the middle lane
ROAD_START_X_M = -50.0
ROAD_LENGTH_M = 2000.0


class _StateObservation(ObservationType):
    """(1 + K, 9) float64, columns OBS_FEATURES: the CAV's row, then the K HDVs within
    `sensor_range_m` of it, nearest first (a gymnasium `Sequence` of rows: K varies as vehicles
    come into and leave range). `info["roles"]` and `info["vehicle_ids"]` name the rows.

    HDV rows have zeros in the control columns. Velocities and accelerations are finite
    differences of the recorded positions over the last step; at reset velocity is the
    vehicle's (speed along its heading, no slip yet) and acceleration is zero.
    """

    def space(self) -> spaces.Space:
        row = spaces.Box(-np.inf, np.inf, shape=(len(OBS_FEATURES),), dtype=np.float64)
        return spaces.Sequence(row, stack=True)

    def observe(self) -> np.ndarray:
        return self.env.observed_matrix()


class _PedalSteeringAction(ActionType):
    """Discrete(9): action = 3 * longitudinal + lateral (see `pipeline.sim.actions`)."""

    def space(self) -> spaces.Space:
        return spaces.Discrete(N_ACTIONS)

    @property
    def vehicle_class(self):
        return CAV

    def act(self, action) -> None:
        self.env.apply_cav_action(int(action))


class CrashImminentEnv(AbstractEnv):
    """The crash-imminent scenario of Dong, Chen & Labi, on highway-env.

    Config keys: those of `ScenarioConfig` (validated, unknown keys rejected; a family's own
    keys under its name, `{"cut_in": {"brake_mps2": 4.0}}`). Reward is
    -1 on the step the CAV crashes and 0 otherwise; `info` carries `crashed`, `collision`
    (None or one of 'at_fault', 'lead', 'follower', 'traffic', 'road_edge'), `family`,
    `success` (only meaningful at the end of an episode), and `roles` and `vehicle_ids` of the
    observation's rows (ids: 0-3 the scenario's ROLES, 4... the background traffic; stable
    over the episode); at reset also `scenario_params`, a flat dict of everything the episode
    drew (family, speeds, each behaviour parameter, each background vehicle).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": SIMULATION_HZ}

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        self.scenario = ScenarioConfig.from_dict(config)
        super().__init__(config=None, render_mode=render_mode)

    def __deepcopy__(self, memo: dict) -> "CrashImminentEnv":
        """An independent copy of the episode (vehicles, controls, RNG state, recorders) that
        shares what no step changes: the lanes, the action and observation spaces, the
        scenario config (all read-only after reset; `VehicleParams` shares itself). Copies are how
        the escape search and the oracle planner look ahead, so this is their cost: sharing
        halves it. Rollouts on a copy are exactly what the episode would do."""
        for shared in self._read_only_parts():
            memo.setdefault(id(shared), shared)
        return copy_instance(self, memo)

    def _read_only_parts(self) -> list:
        parts = [self.action_space, self.observation_space, self.scenario]
        road = getattr(self, "road", None)
        if road is not None:
            network = road.network
            parts += [network, network.graph]
            for ends in network.graph.values():
                parts.append(ends)
                for lanes in ends.values():
                    parts += [lanes, *lanes]
        return parts

    # --- configuration -------------------------------------------------------------------
    @classmethod
    def default_config(cls) -> dict:
        config = super().default_config()
        config.update(
            {
                "simulation_frequency": SIMULATION_HZ,
                "policy_frequency": SIMULATION_HZ,
                "centering_position": [0.4, 0.5],
            }
        )
        return config

    def configure(self, config: dict | None) -> None:
        """Scenario keys are validated through `ScenarioConfig`; highway-env's keys are fixed."""
        if config:
            self.scenario = self.scenario.merged(config)
        super().configure(None)
        self.config.update(
            screen_width=self.scenario.screen_width,
            screen_height=self.scenario.screen_height,
            scaling=self.scenario.scaling,
        )

    def define_spaces(self) -> None:
        self.observation_type = _StateObservation(self)
        self.action_type = _PedalSteeringAction(self)
        self.observation_space = self.observation_type.space()
        self.action_space = self.action_type.space()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """highway-env's reset; `info["scenario_params"]` holds what the episode drew (flat)."""
        if options:
            unknown = set(options) - {"config"}
            if unknown:
                raise ConfigError(f"unknown reset option(s) {sorted(unknown)}; only 'config' is accepted")
        obs, info = super().reset(seed=seed, options=options)
        info["scenario_params"] = dict(self.scenario_params)
        return obs, info

    # --- scene ---------------------------------------------------------------------------
    def _reset(self) -> None:
        sc = self.scenario
        rng = self.np_random
        self.family = draw_family(sc.family, rng)
        self.road = self._create_road()
        self._create_vehicles(rng)
        self.controls = ControlState()
        self._prev_velocity = np.array([v.velocity for v in self.road.vehicles])  # (V, 2), by vehicle id
        self._accel = np.zeros_like(self._prev_velocity)
        self._last_position = np.array([v.position for v in self.road.vehicles])
        # the sensor's own generator, seeded from the episode's: noise never shifts a scene draw
        # (and with no noise, nothing is drawn: noise-free episodes are as before)
        noisy = sc.sensor_noise_pos_m > 0 or sc.sensor_noise_vel_mps > 0
        self._sensor_rng = np.random.default_rng(int(rng.integers(2**63))) if noisy else None

    def _create_road(self) -> Road:
        w = self.scenario.lane_width_m
        net = RoadNetwork()
        c, s, n = LineType.CONTINUOUS_LINE, LineType.STRIPED, LineType.NONE
        line_types = [(c, s), (n, s), (n, c)]
        for lane in range(N_LANES):
            net.add_lane(
                "a",
                "b",
                XLane(
                    [ROAD_START_X_M, lane * w],
                    [ROAD_START_X_M + ROAD_LENGTH_M, lane * w],
                    width=w,
                    line_types=line_types[lane],
                    speed_limit=40.0,
                ),
            )
        edges = [
            RoadEdge(None, -w / 2, -1, ROAD_LENGTH_M, ROAD_START_X_M),
            RoadEdge(None, (N_LANES - 0.5) * w, +1, ROAD_LENGTH_M, ROAD_START_X_M),
        ]
        road = ScenarioRoad(network=net, np_random=self.np_random, record_history=False, road_objects=edges)
        for edge in edges:
            edge.road = road
        return road

    def _create_vehicles(self, rng: np.random.Generator) -> None:
        """The CAV, the family's HDVs (`FAMILY_ROLES`, placed by its builder) and the follower.
        Draw order: the speed noise, the family's parameters (field order), the follower's
        keys, then whatever the builder draws. Everything drawn is in `self.scenario_params`."""
        sc = self.scenario
        road = self.road
        w = sc.lane_width_m
        params = sc.vehicle_params()
        noise = rng.normal(0.0, sc.speed_noise, size=len(ROLES)) if sc.speed_noise > 0 else np.zeros(len(ROLES))
        speeds = dict(zip(ROLES, sc.speed + noise))
        family_params = sc.family_params(self.family).drawn(rng)
        follower_params = sc.drawn_follower(rng)
        fixed = family_params.fixed_scene(sc)  # a grid cell: exact speeds, follower out of reach, its length
        if fixed is not None:
            speeds = dict(fixed.speeds_mps)
            follower_params.update(fixed.follower)
        self._duration_s = fixed.duration_s if fixed is not None else sc.duration
        self._sensor_range_m = fixed.sensor_range_m if fixed is not None else sc.sensor_range_m

        cav = CAV(road, [0.0, CAV_LANE * w], 0.0, speeds["cav"], params=params)
        scene = Scene(road=road, scenario=sc, speeds=speeds, rng=rng, vehicle_params=params, cav_lane=CAV_LANE)
        placed = FAMILIES[self.family].build(family_params, scene)
        if tuple(placed) != FAMILY_ROLES:
            raise RuntimeError(f"family {self.family!r} placed roles {tuple(placed)}, expected {FAMILY_ROLES}")
        follower = FollowerVehicle(
            road,
            [-follower_params["follower_behind_m"], CAV_LANE * w],
            0.0,
            speeds["follower"],
            params=params,
            delay_steps=int(round(follower_params["reaction_delay_s"] * SIMULATION_HZ)),
            time_headway_s=follower_params["follower_time_headway_s"],
            min_gap_m=follower_params["follower_min_gap_m"],
        )
        self.scenario_params = {
            "family": self.family,
            "speed": float(sc.speed),
            **{f"speed_mps.{role}": float(v) for role, v in speeds.items()},
            **family_params.flat(),
            **follower_params,
            **scene.drawn,
        }
        by_role = {"cav": cav, **placed, "follower": follower}
        road.vehicles = [by_role[role] for role in ROLES]  # ROLES order; the CAV first
        self.controlled_vehicles = [cav]
        self.vehicles_by_role = dict(zip(ROLES, road.vehicles))
        road.vehicles += self._create_traffic(rng, params)
        for vehicle_id, v in enumerate(road.vehicles):
            v.vehicle_id = vehicle_id

    def _create_traffic(self, rng: np.random.Generator, params: VehicleParams) -> list:
        """`traffic_vehicles` background drivers, drawn after everything else (no traffic: no
        draw, so the scene is as without the keys). Per vehicle: a lane, a start x in
        `traffic_span_m`, then `TRAFFIC_KEYS`; a draw whose lane is not clear of every vehicle
        in it by one length plus `traffic_gap_s` at the faster speed is drawn again."""
        sc = self.scenario
        w = sc.lane_width_m
        placed = list(self.road.vehicles)
        traffic = []
        for k in range(sc.traffic_vehicles):
            for _ in range(200):
                lane = int(rng.integers(N_LANES))
                x = float(rng.uniform(*sc.traffic_span_m))
                drawn = sc.drawn_traffic_vehicle(rng)
                speed = max(sc.speed + drawn["traffic_speed_delta_mps"], 1.0)
                if all(
                    abs(v.position[0] - x) >= v.LENGTH + sc.traffic_gap_s * max(speed, v.speed)
                    for v in placed
                    if abs(v.position[1] - lane * w) < w / 2
                ):
                    break
            else:
                raise ConfigError(
                    f"could not place background vehicle {k + 1} of traffic_vehicles={sc.traffic_vehicles} "
                    f"in traffic_span_m={list(sc.traffic_span_m)}: widen the span or place fewer"
                )
            vehicle = TrafficVehicle(
                self.road,
                [x, lane * w],
                0.0,
                speed,
                params=params,
                time_headway_s=drawn["traffic_time_headway_s"],
                politeness=drawn["traffic_politeness"],
                delta=drawn["traffic_delta"],
            )
            placed.append(vehicle)
            traffic.append(vehicle)
            self.scenario_params.update(
                {f"traffic.{k}.lane": lane, f"traffic.{k}.x_m": x, **{f"traffic.{k}.{n}": v for n, v in drawn.items()}}
            )
        return traffic

    # --- dynamics ------------------------------------------------------------------------
    def apply_cav_action(self, action: int) -> None:
        """Pedals and wheel after `action`, as targets for the CAV's actuators (which then
        ramp at their rate limits; the tyres deliver what friction allows)."""
        self.controls = apply_action(self.controls, action, self.scenario)
        steering, accel = actuator_targets(*self.controls.as_tuple(), self.scenario)
        self.vehicle.act({"acceleration": accel, "steering": steering})

    def _simulate(self, action=None) -> None:
        if action is not None:
            self.action_type.act(action)
        self.road.act()
        self.road.step(DT_S)
        self.steps += 1
        velocity = (self._positions() - self._last_position) / DT_S
        self._accel = (velocity - self._prev_velocity) / DT_S
        self._prev_velocity = velocity
        self._automatic_rendering()
        self.enable_auto_render = False

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action must be an integer in [0, {N_ACTIONS}), got {action!r}")
        self._last_position = self._positions()
        return super().step(action)

    def _positions(self) -> np.ndarray:
        return np.array([v.position for v in self.road.vehicles])

    def state_matrix(self) -> np.ndarray:
        """(V, 9) array of every vehicle, the truth: rows by vehicle id (ROLES, then the
        background traffic), columns OBS_FEATURES (see `_StateObservation`)."""
        out = np.zeros((len(self.road.vehicles), len(OBS_FEATURES)))
        out[:, 0:2] = self._positions()
        out[:, 2:4] = self._prev_velocity
        out[:, 4:6] = self._accel
        out[0, 6:9] = self.controls.as_tuple()
        return out

    @property
    def vehicle_roles(self) -> tuple[str, ...]:
        """The role of each vehicle id (the rows of `state_matrix`)."""
        return tuple(v.role for v in self.road.vehicles)

    def observed_matrix(self) -> np.ndarray:
        """`state_matrix` as the CAV's sensors report it: the CAV's row (exact), then the HDVs
        within `sensor_range_m` (a grid cell: its own range) of it (centre to centre, true
        positions), nearest first, with
        N(0, `sensor_noise_pos_m`) on each one's x, y and N(0, `sensor_noise_vel_mps`) on its vx,
        vy, drawn anew every step. `observed_ids` holds the rows' vehicle ids. The simulation and
        the success check use the truth."""
        truth = self.state_matrix()
        distance = np.hypot(*(truth[1:, 0:2] - truth[0, 0:2]).T)
        order = np.argsort(distance, kind="stable")
        reach = getattr(self, "_sensor_range_m", self.scenario.sensor_range_m)  # a grid cell's own range
        ids = np.concatenate([[0], 1 + order[distance[order] <= reach]])
        out = truth[ids]
        if self._sensor_rng is not None:
            sc, n = self.scenario, len(out) - 1
            out[1:, 0:2] += self._sensor_rng.normal(0.0, sc.sensor_noise_pos_m, size=(n, 2))
            out[1:, 2:4] += self._sensor_rng.normal(0.0, sc.sensor_noise_vel_mps, size=(n, 2))
        self.observed_ids = tuple(int(i) for i in ids)
        return out

    @property
    def road_edges_y(self) -> tuple[float, float]:
        """y [m] of the low-y and high-y road edge lines, read from the road's edge objects."""
        edges = sorted((o for o in self.road.objects if isinstance(o, RoadEdge)), key=lambda o: o.side)
        return tuple(float(e.line_y_m) for e in edges)

    # --- outcome -------------------------------------------------------------------------
    @property
    def collision(self) -> str | None:
        cav = self.vehicle
        if cav.collided_with is not None:
            return cav.collided_with
        if cav.crashed:
            return "unknown"
        if not cav.on_road:
            return ROAD_EDGE
        return None

    def _reward(self, action) -> float:
        return -1.0 if self.collision is not None else 0.0

    def _is_terminated(self) -> bool:
        return self.collision is not None

    def _is_truncated(self) -> bool:
        return self.steps >= self.max_steps

    @property
    def max_steps(self) -> int:
        """Steps of the episode: `duration`, or the grid cell's own length."""
        return int(round(getattr(self, "_duration_s", self.scenario.duration) * SIMULATION_HZ))

    def _info(self, obs, action=None) -> dict:
        collision = self.collision
        return {
            "crashed": collision is not None,
            "collision": collision,
            "success": collision is None and self.steps >= self.max_steps,
            "family": self.family,
            "time_s": self.steps * DT_S,
            "roles": tuple(self.road.vehicles[i].role for i in self.observed_ids),
            "vehicle_ids": self.observed_ids,
        }

    # --- rendering -----------------------------------------------------------------------
    def render(self):
        """RGB frame; the road edges are drawn by their lane lines, not as objects."""
        objects, self.road.objects = self.road.objects, []
        try:
            return super().render()
        finally:
            self.road.objects = objects
