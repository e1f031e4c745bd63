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
from highway_env.road.lane import LineType, StraightLane
from highway_env.road.road import Road, RoadNetwork

from pipeline.sim.actions import ControlState, N_ACTIONS, apply_action
from pipeline.errors import ConfigError
from pipeline.sim.config import ScenarioConfig
from pipeline.sim.families import FAMILIES, FAMILY_ROLES, Scene, draw_family
from pipeline.sim.features import CONTROL_FEATURES, OBS_FEATURES, STATE_FEATURES  # noqa: F401 - re-exported
from pipeline.sim.vehicles import CAV, ROAD_EDGE, ROLES, FollowerVehicle, RoadEdge


SIMULATION_HZ = 20  # the paper's 0.05 s step, for both simulation and policy
DT_S = 1.0 / SIMULATION_HZ
N_LANES = 3
CAV_LANE = 1  # the middle lane
ROAD_START_X_M = -50.0
ROAD_LENGTH_M = 2000.0


class _StateObservation(ObservationType):
    """(4, 9) float64: one row per role (ROLES order), columns OBS_FEATURES.

    HDV rows have zeros in the control columns. Velocities and accelerations are finite
    differences of the recorded positions over the last step; at reset velocity is the
    vehicle's (speed along its heading, no slip yet) and acceleration is zero.
    """

    def space(self) -> spaces.Space:
        return spaces.Box(-np.inf, np.inf, shape=(len(ROLES), len(OBS_FEATURES)), dtype=np.float64)

    def observe(self) -> np.ndarray:
        return self.env.state_matrix()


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
    (None or one of 'at_fault', 'lead', 'follower', 'road_edge'), `family`, `success`
    (only meaningful at the end of an episode) and `roles`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": SIMULATION_HZ}

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        self.scenario = ScenarioConfig.from_dict(config)
        super().__init__(config=None, render_mode=render_mode)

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
        if options:
            unknown = set(options) - {"config"}
            if unknown:
                raise ConfigError(f"unknown reset option(s) {sorted(unknown)}; only 'config' is accepted")
        return super().reset(seed=seed, options=options)

    # --- scene ---------------------------------------------------------------------------
    def _reset(self) -> None:
        sc = self.scenario
        rng = self.np_random
        self.family = draw_family(sc.family, rng)
        self.road = self._create_road()
        self._create_vehicles(rng)
        self.controls = ControlState()
        self._prev_velocity = {v.role: v.velocity.copy() for v in self.road.vehicles}
        self._accel = {v.role: np.zeros(2) for v in self.road.vehicles}
        self._last_position = {v.role: v.position.copy() for v in self.road.vehicles}

    def _create_road(self) -> Road:
        w = self.scenario.lane_width_m
        net = RoadNetwork()
        c, s, n = LineType.CONTINUOUS_LINE, LineType.STRIPED, LineType.NONE
        line_types = [(c, s), (n, s), (n, c)]
        for lane in range(N_LANES):
            net.add_lane(
                "a",
                "b",
                StraightLane(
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
        road = Road(network=net, np_random=self.np_random, record_history=False, road_objects=edges)
        for edge in edges:
            edge.road = road
        return road

    def _create_vehicles(self, rng: np.random.Generator) -> None:
        """The CAV, the family's HDVs (`FAMILY_ROLES`, placed by its builder) and the follower;
        the speed noise is drawn first, then whatever the family draws."""
        sc = self.scenario
        road = self.road
        w = sc.lane_width_m
        params = sc.vehicle_params()
        noise = rng.normal(0.0, sc.speed_noise, size=len(ROLES)) if sc.speed_noise > 0 else np.zeros(len(ROLES))
        speeds = dict(zip(ROLES, sc.speed + noise))

        cav = CAV(road, [0.0, CAV_LANE * w], 0.0, speeds["cav"], params=params)
        scene = Scene(road=road, scenario=sc, speeds=speeds, rng=rng, vehicle_params=params, cav_lane=CAV_LANE)
        placed = FAMILIES[self.family].build(sc.family_params(self.family), scene)
        if tuple(placed) != FAMILY_ROLES:
            raise RuntimeError(f"family {self.family!r} placed roles {tuple(placed)}, expected {FAMILY_ROLES}")
        follower = FollowerVehicle(
            road,
            [-sc.follower_behind_m, CAV_LANE * w],
            0.0,
            speeds["follower"],
            params=params,
            delay_steps=int(round(sc.reaction_delay_s * SIMULATION_HZ)),
            time_headway_s=sc.follower_time_headway_s,
            min_gap_m=sc.follower_min_gap_m,
        )
        by_role = {"cav": cav, **placed, "follower": follower}
        road.vehicles = [by_role[role] for role in ROLES]  # ROLES order; the CAV first
        self.controlled_vehicles = [cav]
        self.vehicles_by_role = dict(zip(ROLES, road.vehicles))

    # --- dynamics ------------------------------------------------------------------------
    def apply_cav_action(self, action: int) -> None:
        """Pedals and wheel after `action`, as targets for the CAV's actuators (which then
        ramp at their rate limits; the tyres deliver what friction allows)."""
        sc = self.scenario
        self.controls = apply_action(self.controls, action, sc)
        self.vehicle.act(
            {
                "acceleration": self.controls.throttle * sc.max_accel_mps2 - self.controls.brake * sc.max_decel_mps2,
                "steering": self.controls.steering * sc.max_steering_rad,
            }
        )

    def _simulate(self, action=None) -> None:
        if action is not None:
            self.action_type.act(action)
        self.road.act()
        self.road.step(DT_S)
        self.steps += 1
        for v in self.road.vehicles:
            velocity = (v.position - self._last_position[v.role]) / DT_S
            self._accel[v.role] = (velocity - self._prev_velocity[v.role]) / DT_S
            self._prev_velocity[v.role] = velocity
        self._automatic_rendering()
        self.enable_auto_render = False

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action must be an integer in [0, {N_ACTIONS}), got {action!r}")
        self._last_position = {v.role: v.position.copy() for v in self.road.vehicles}
        return super().step(action)

    def state_matrix(self) -> np.ndarray:
        """(4, 9) array: rows ROLES, columns OBS_FEATURES (see `_StateObservation`)."""
        out = np.zeros((len(ROLES), len(OBS_FEATURES)))
        for i, v in enumerate(self.road.vehicles):
            out[i, 0:2] = v.position
            out[i, 2:4] = self._prev_velocity[v.role]
            out[i, 4:6] = self._accel[v.role]
        out[0, 6:9] = self.controls.as_tuple()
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
        return int(round(self.scenario.duration * SIMULATION_HZ))

    def _info(self, obs, action=None) -> dict:
        collision = self.collision
        return {
            "crashed": collision is not None,
            "collision": collision,
            "success": collision is None and self.steps >= self.max_steps,
            "family": self.family,
            "time_s": self.steps * DT_S,
            "roles": ROLES,
        }

    # --- rendering -----------------------------------------------------------------------
    def render(self):
        """RGB frame; the road edges are drawn by their lane lines, not as objects."""
        objects, self.road.objects = self.road.objects, []
        try:
            return super().render()
        finally:
            self.road.objects = objects
