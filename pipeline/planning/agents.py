"""Policies that drive the CAV: the MPC agent and the baselines. One interface:
`reset(env, obs)` at the start of an episode, `act(env, obs) -> action` every step.

Agents are built by name from the `planner` config through `PLANNERS` (a registry, so
swapping a planner is a config change): `mpc` (random shooting on the learned models, the
paper's), `cem`, `oracle` (random shooting or CEM on copies of the true simulator), and the
baselines `noop`, `brake`, `idm`.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle

from pipeline.planning.cost import TTCCost
from pipeline.planning.dynamics import History, LearnedDynamics, TrueDynamics
from pipeline.planning.optimizers import OPTIMIZERS
from pipeline.sim.actions import BRAKE, GAS, HOLD, KEEP, LEFT, RIGHT, STRAIGHT


class TimedPolicy:
    """Records the wall time of every decision [ms]."""

    def __init__(self) -> None:
        self.decision_ms: list[float] = []

    def act(self, env, obs) -> int:
        start = time.perf_counter()
        action = self._act(env, obs)
        self.decision_ms.append(1e3 * (time.perf_counter() - start))
        return action

    def reset(self, env, obs) -> None:
        pass


class MPCAgent(TimedPolicy):
    """Model predictive control: each step, optimise an H-step action sequence through the
    dynamics backend and execute its first action (then replan)."""

    def __init__(self, dynamics, optimizer, window: int):
        super().__init__()
        self.dynamics, self.optimizer = dynamics, optimizer
        self.history = History(window)

    def reset(self, env, obs) -> None:
        self.history.reset(obs)
        self._first = True

    def _act(self, env, obs) -> int:
        if not self._first:
            self.history.push(obs)
        self._first = False
        self.dynamics.prepare(env, self.history.array())
        return int(self.optimizer.optimize(self.dynamics.cost_of)[0])


class NoopAgent(TimedPolicy):
    """keep/keep every step."""

    def _act(self, env, obs) -> int:
        return KEEP


class BrakeAgent(TimedPolicy):
    """Automatic emergency braking: full brake while the TTC to any vehicle ahead of the CAV
    is below `ttc_threshold_s`, else keep; the wheel is held."""

    def __init__(self, cost: TTCCost, ttc_threshold_s: float):
        super().__init__()
        self.cost, self.threshold = cost, ttc_threshold_s

    def _act(self, env, obs) -> int:
        ttc = self.cost.vehicle_ttc(obs[0, 0:2], obs[0, 2:4], obs[1:, 0:2], obs[1:, 2:4])
        ahead = obs[1:, 0] > obs[0, 0]
        danger = bool(np.any(ttc[ahead] < self.threshold))
        return 3 * (BRAKE if danger else HOLD) + STRAIGHT


class IDMAgent(TimedPolicy):
    """The CAV driven like a human by highway-env's IDM (longitudinal) and MOBIL (lane
    changes), through the same discrete actions: gas/brake when IDM asks for more than
    `accel_deadband_mps2` either way, and the wheel moved towards IDM's steering angle."""

    def __init__(self, accel_deadband_mps2: float = 0.5):
        super().__init__()
        self.deadband = accel_deadband_mps2

    def reset(self, env, obs) -> None:
        cav = env.vehicle
        self.shadow = IDMVehicle(env.road, cav.position.copy(), cav.heading, cav.speed, target_speed=cav.speed)
        self.shadow.LENGTH, self.shadow.WIDTH = cav.LENGTH, cav.WIDTH

    def _act(self, env, obs) -> int:
        cav, shadow = env.vehicle, self.shadow
        shadow.position, shadow.heading, shadow.speed = cav.position.copy(), cav.heading, cav.speed
        shadow.lane_index, shadow.lane = cav.lane_index, cav.lane
        vehicles = env.road.vehicles
        i = vehicles.index(cav)
        vehicles[i] = shadow  # let IDM/MOBIL see the scene from the CAV's place
        try:
            shadow.act()
        finally:
            vehicles[i] = cav
        accel = shadow.action["acceleration"]
        longitudinal = GAS if accel > self.deadband else BRAKE if accel < -self.deadband else HOLD
        wheel_target = shadow.action["steering"] / env.scenario.max_steering_rad
        wheel = env.controls.steering
        step = env.scenario.steering_step
        lateral = RIGHT if wheel_target > wheel + step / 2 else LEFT if wheel_target < wheel - step / 2 else STRAIGHT
        return 3 * longitudinal + lateral


def _cost(pc) -> TTCCost:
    c = pc.cost
    return TTCCost(
        t_safe_s=c["T_safe"], d_s_m=c["d_s"], lam=c["lambda"], edge_margin_m=c["edge_margin_m"], circles=int(c["circles"])
    )


def _optimizer(pc, rng):
    cls = OPTIMIZERS[pc.optimizer]
    kwargs = {"iterations": pc.cem_iterations, "alpha": pc.cem_alpha} if pc.optimizer == "cem" else {}
    return cls(pc.n, pc.h, rng, constant_candidates=pc.constant_candidates, **kwargs)


def build_mpc(pc, app, rng, load_models: Callable):
    f_cav, f_hdv = load_models()
    dyn = LearnedDynamics(f_cav, f_hdv, _cost(pc), pc.cost["discount"], app.scenario, pc.tail_steps)
    return MPCAgent(dyn, _optimizer(pc, rng), app.window)


def build_oracle(pc, app, rng, load_models: Callable):
    return MPCAgent(TrueDynamics(_cost(pc), pc.cost["discount"], tail_steps=pc.tail_steps), _optimizer(pc, rng), app.window)


PLANNERS: dict[str, Callable] = {
    "mpc": build_mpc,
    "oracle": build_oracle,
    "noop": lambda pc, app, rng, load_models: NoopAgent(),
    "brake": lambda pc, app, rng, load_models: BrakeAgent(_cost(pc), pc.brake_ttc_s),
    "idm": lambda pc, app, rng, load_models: IDMAgent(pc.idm_accel_deadband_mps2),
}
"""name -> builder(planner_cfg, app_cfg, rng, load_models) -> policy. `cem` is `mpc` with
`optimizer: cem` (conf/planner/cem.yaml)."""


def build_planner(app, rng: np.random.Generator, load_models: Callable):
    return PLANNERS[app.planner.kind](app.planner, app, rng, load_models)
