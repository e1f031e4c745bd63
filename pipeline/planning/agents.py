"""Policies that drive the CAV: the MPC agent and the baselines. One interface:
`reset(env, obs)` at the start of an episode, `act(env, obs) -> action` every step.

Every policy is built from the `planner` config node by `pipeline.components.build`: the node's
`_target_` is one of the classes below, its keys are the class's own arguments, and its
nested nodes (`optimizer`, `cost`, `dynamics`) are components too (`conf/planner/`). So
swapping a planner, an optimizer or a cost is a config change, and a new one is a class plus
a YAML file. `mpc` is random shooting on the learned models (the paper's), `cem` the same
with CEM, `oracle` either on copies of the true simulator; `noop`, `brake`, `idm` are baselines.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle

from pipeline import components
from pipeline.planning.checks import AT_LEAST_ONE, FRACTION_ABOVE_ZERO, FRACTION_BELOW_ONE, NON_NEGATIVE, POSITIVE, require
from pipeline.planning.collision import predicted_crashes
from pipeline.planning.cost import TTCCost
from pipeline.planning.dynamics import PROPAGATIONS, ObservationWindow, Scene, with_tail
from pipeline.planning.envelope import demand_excess
from pipeline.planning.intents import boxed, with_intents
from pipeline.sim.actions import BRAKE, GAS, HOLD, KEEP, LEFT, RIGHT, STRAIGHT, action_controls
from pipeline.sim.env import DT_S
from pipeline.sim.features import POSITION, STATE, STEERING, VELOCITY  # the observation's columns start with the state's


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
    dynamics backend and execute its first action (then replan).

    The objective of a batch of sequences (B, H): append `tail_steps` of keep/keep (the
    consequences of where the plan leaves the CAV), roll out `particles` futures as
    `propagation` says (P, B, H', V, 6), per-step costs from `cost.of_states` (zero where a state
    does not count), discounted by `discount`**k and summed, `crash_cost` per step at and after
    a collision (undiscounted), then aggregated over particles by `risk`: `mean`, `max` (the
    worst particle) or `cvar` (the mean of the worst `risk_alpha` share of particles).
    `warm_start`: pass the previous plan shifted by one step (keep/keep appended) to the
    optimizer as `x0`; the optimizer is `reset()` and the plan dropped per episode.
    `crash_check`: a collision in the predicted states (footprints overlap, or the CAV reaches
    a road edge: `pipeline.planning.collision`) costs `crash_cost` per step at and after it,
    as a crash in the true simulator's rollouts does; the predicted states after it still
    count, so candidates that crash at the same step are still ranked by their TTC cost.
    `intent_probability` > 0: each HDV alongside in an adjacent lane may start a lane change
    towards the CAV now (`pipeline.planning.intents`, over `intent_duration_s`, for drivers
    within `intent_range_m` along the road); each such hypothesis is one more particle, and
    with `risk=mean` the nominal future weighs 1 - `intent_probability`, the hypotheses share
    the rest (`max`: the worst of them all). 0 = the paper's one predicted future.
    `intent_when`: `always`, or `boxed`: only at decisions where the CAV has no free lane beside
    it (`pipeline.planning.intents.boxed`; needs `scenario`, for the lane width).
    `envelope_cost` > 0: each step whose commands ask the tyres for more than
    `envelope_margin * mu * g` costs `envelope_cost` per m/s^2 of the excess, discounted like the
    TTC cost (`pipeline.planning.envelope`: the stable handling envelope; needs `scenario`).
    """

    RISKS = ("mean", "max", "cvar")
    INTENT_WHEN = ("always", "boxed")

    def __init__(
        self,
        dynamics,
        optimizer,
        cost: TTCCost,
        discount: float,
        tail_steps: int,
        crash_cost: float,
        warm_start: bool,
        particles: int,
        propagation: str,
        risk: str,
        risk_alpha: float,
        window: int,
        crash_check: bool = False,
        intent_probability: float = 0.0,
        intent_duration_s: float = 2.0,
        intent_range_m: float = 15.0,
        intent_when: str = "always",
        envelope_cost: float = 0.0,
        envelope_margin: float = 1.0,
        scenario=None,
    ):
        super().__init__()
        self.check_params(
            {"discount": discount, "tail_steps": tail_steps, "crash_cost": crash_cost, "particles": particles,
             "propagation": propagation, "risk": risk, "risk_alpha": risk_alpha, "crash_check": crash_check,
             "intent_probability": intent_probability, "intent_duration_s": intent_duration_s, "intent_range_m": intent_range_m,
             "intent_when": intent_when, "envelope_cost": envelope_cost, "envelope_margin": envelope_margin}  # fmt: skip
        )
        if envelope_cost > 0 and scenario is None:
            raise ValueError("envelope_cost: needs the scenario (its friction coefficient and actuator limits)")
        if intent_probability > 0 and intent_when == "boxed" and scenario is None:
            raise ValueError("intent_when: boxed needs the scenario (its lane width)")
        self.dynamics, self.optimizer, self.cost = dynamics, optimizer, cost
        self.discount, self.tail_steps, self.crash_cost, self.warm_start = discount, tail_steps, crash_cost, warm_start
        self.particles, self.propagation, self.risk, self.risk_alpha = particles, propagation, risk, risk_alpha
        self.crash_check = crash_check
        self.intent_probability, self.intent_duration_s, self.intent_range_m = intent_probability, intent_duration_s, intent_range_m
        self.intent_when = intent_when
        self.envelope_cost, self.envelope_margin, self.scenario = envelope_cost, envelope_margin, scenario
        self.history = ObservationWindow(window)
        self.model_evaluations: list[int] = []  # per decision: network evaluations x sequences x steps
        self._evaluations = 0

    @classmethod
    def check_params(cls, params: dict) -> None:
        require(params, AT_LEAST_ONE, "particles")
        if "propagation" in params and params["propagation"] not in PROPAGATIONS:
            raise ValueError(f"propagation: must be one of {PROPAGATIONS}, got {params['propagation']!r}")
        if "risk" in params and params["risk"] not in cls.RISKS:
            raise ValueError(f"risk: must be one of {cls.RISKS}, got {params['risk']!r}")
        require(params, FRACTION_ABOVE_ZERO, "risk_alpha", "discount")
        require(params, NON_NEGATIVE, "tail_steps")
        require(params, POSITIVE, "crash_cost")
        for key in ("warm_start", "crash_check"):
            if key in params and not isinstance(params[key], (bool, np.bool_)):
                raise ValueError(f"{key}: must be true or false, got {params[key]!r}")
        require(params, FRACTION_BELOW_ONE, "intent_probability")
        if "intent_when" in params and params["intent_when"] not in cls.INTENT_WHEN:
            raise ValueError(f"intent_when: must be one of {cls.INTENT_WHEN}, got {params['intent_when']!r}")
        require(params, POSITIVE, "intent_duration_s", "intent_range_m", "envelope_margin")
        require(params, NON_NEGATIVE, "envelope_cost")
        if params.get("intent_probability", 0) > 0:
            if params.get("particles", 1) > 1:
                raise ValueError(f"intent_probability: intent hypotheses extend one predicted future; set particles=1 (got {params['particles']})")
            if params.get("risk") == "cvar":
                raise ValueError("intent_probability: not defined with risk=cvar (use mean or max)")

    def reset(self, env, obs) -> None:
        self.history.reset(obs, getattr(env, "observed_ids", None))
        self._first = True
        self._plan = None
        self.optimizer.reset()

    def objective(self, scene: Scene) -> Callable[[np.ndarray], np.ndarray]:
        """(B, H) action sequences -> (B,) costs, from `scene`."""
        current = None if self.intent_probability == 0 else scene.history[-1, :, STATE]
        hedge = current is not None and (
            self.intent_when == "always" or boxed(current, scene.edges_y, self.intent_range_m, self.scenario.lane_width_m)
        )

        def cost_of(actions: np.ndarray) -> np.ndarray:
            actions = with_tail(actions, self.tail_steps)
            out = self.dynamics.rollout(actions, self.particles, self.propagation)  # states (P, B, H', V, 6)
            # network evaluations: with sampled particles (ts1, tsinf) each particle runs one
            # member; one expected future (P = 1) runs every member
            particles = out.states.shape[0]
            nets = particles if particles > 1 else getattr(self.dynamics, "members", 1)
            self._evaluations += nets * actions.shape[0] * actions.shape[1]
            states, crashed, valid, weights = out.states, out.crashed, out.valid, None
            if hedge:
                states, weights = with_intents(states, current, self.intent_probability, self.intent_duration_s, self.intent_range_m, DT_S)
                crashed, valid = (np.repeat(m, len(states), axis=0) for m in (crashed, valid))
            step_costs = np.where(valid, self.cost.of_states(states, scene.edges_y), 0.0)  # (P, B, H')
            if self.envelope_cost > 0:
                controls = out.controls if out.controls is not None else action_controls(actions, scene.history[-1, 0, STEERING], self.scenario)
                speed = np.linalg.norm(states[..., 0, VELOCITY], axis=-1)  # the CAV's, (P, B, H')
                excess = demand_excess(controls, speed, self.scenario, self.envelope_margin)
                step_costs = step_costs + self.envelope_cost * np.where(valid, excess, 0.0)
            total = step_costs @ (self.discount ** np.arange(actions.shape[1]))  # (P, B)
            if self.crash_check:
                crashed = crashed | predicted_crashes(states, scene.edges_y, self.cost.length_m, self.cost.width_m, DT_S)
            if crashed.any():
                total = total + self.crash_cost * crashed.sum(axis=-1)
            return aggregate(total, self.risk, self.risk_alpha, weights)

        return cost_of

    def _act(self, env, obs) -> int:
        if not self._first:
            self.history.push(obs, getattr(env, "observed_ids", None))
        self._first = False
        scene = Scene.observe(env, self.history.array())
        self.dynamics.prepare(scene)
        self._evaluations = 0
        x0 = None
        if self.warm_start and self._plan is not None:
            x0 = np.concatenate([self._plan[1:], [KEEP]])
        plan = np.asarray(self.optimizer.optimize(self.objective(scene), x0))
        self.model_evaluations.append(self._evaluations)
        self._plan = plan
        return int(plan[0])


def aggregate(costs: np.ndarray, risk: str, alpha: float, weights: np.ndarray | None = None) -> np.ndarray:
    """(P, B) particle costs -> (B,): `mean` (weighted by `weights` (P,) when given), `max`, or
    `cvar` = the mean of the ceil(alpha P) costliest particles (alpha = 1: the mean; alpha -> 0:
    the max)."""
    if risk == "mean" or len(costs) == 1:
        return costs.mean(axis=0) if weights is None else weights @ costs
    if risk == "max":
        return costs.max(axis=0)
    worst = int(np.ceil(alpha * len(costs)))
    return np.sort(costs, axis=0)[-worst:].mean(axis=0)


class NoopAgent(TimedPolicy):
    """keep/keep every step."""

    def _act(self, env, obs) -> int:
        return KEEP


class BrakeAgent(TimedPolicy):
    """Automatic emergency braking: full brake while the TTC to any vehicle ahead of the CAV
    is below `ttc_threshold_s`, else keep; the wheel is held."""

    def __init__(self, cost: TTCCost, ttc_threshold_s: float):
        super().__init__()
        self.check_params({"ttc_threshold_s": ttc_threshold_s})
        self.cost, self.threshold = cost, ttc_threshold_s

    @staticmethod
    def check_params(params: dict) -> None:
        require(params, POSITIVE, "ttc_threshold_s")

    def _act(self, env, obs) -> int:
        ttc = self.cost.vehicle_ttc(obs[0, POSITION], obs[0, VELOCITY], obs[1:, POSITION], obs[1:, VELOCITY])
        ahead = obs[1:, POSITION.start] > obs[0, POSITION.start]
        danger = bool(np.any(ttc[ahead] < self.threshold))
        return 3 * (BRAKE if danger else HOLD) + STRAIGHT


class IDMAgent(TimedPolicy):
    """The CAV driven like a human by highway-env's IDM (longitudinal) and MOBIL (lane
    changes), through the same discrete actions: gas/brake when IDM asks for more than
    `accel_deadband_mps2` either way, and the wheel moved towards IDM's steering angle."""

    def __init__(self, accel_deadband_mps2: float):
        super().__init__()
        self.check_params({"accel_deadband_mps2": accel_deadband_mps2})
        self.deadband = accel_deadband_mps2

    @staticmethod
    def check_params(params: dict) -> None:
        require(params, NON_NEGATIVE, "accel_deadband_mps2")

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


def build_planner(planner: dict, *, rng: np.random.Generator, window: int, scenario, load_models: Callable):
    """The policy of a validated `planner` node (its `name` is for tracking only). The
    predictors are loaded, by `load_models() -> (f_cav, f_hdv)`, only if a component asks."""
    pair: list = []

    def model(i: int):
        if not pair:
            pair.extend(load_models())
        return pair[i]

    provide = {"rng": lambda: rng, "window": lambda: window, "scenario": lambda: scenario, "f_cav": lambda: model(0), "f_hdv": lambda: model(1)}
    return components.build(without_name(planner), "planner", provide)


def without_name(planner: dict) -> dict:
    return {k: v for k, v in planner.items() if k != "name"}


def needs_models(planner: dict) -> bool:
    """Whether this planner drives with the learned predictors (else none are loaded)."""
    return components.wants(without_name(planner), "f_cav")
