"""What an MPC planner rolls its candidate action sequences through: dynamics backends with
one contract (mbrl-lib's `ModelEnv.evaluate_action_sequences`, split in two):

    prepare(scene)                        once per decision
    rollout(actions (B, H)) -> Rollout    states (P, B, H, V, 6)

P is the particle axis (1 for deterministic models and the true simulator; `particles` futures
per candidate from a stochastic model, propagated as `propagation` says), V the vehicles of the
scene (the CAV first, then any number of HDVs), the last axis `STATE_FEATURES`. Scoring is not
the backend's business: the objective (`pipeline.planning.objective`) turns the states into
per-step costs, discounts and aggregates the particles once. `evaluations` counts the network
evaluations (members or particles x sequences x steps) since the last `prepare`.

- `LearnedDynamics`: the paper's f_CAV / f_HDV predictors. The HDV futures do not depend on
  the CAV's actions, so they are predicted once per decision; all B CAV rollouts run as one batch.
- `TrueDynamics`: copies of the true simulator (`copy.deepcopy` of the env), the oracle
  ceiling; `Rollout.crashed` marks the steps from a collision on.
- `KnownEgoDynamics`: the CAV on its own vehicle model (copies of its single-track state, as an
  ego vehicle knows its own dynamics), the HDVs on the learned f_HDV. A diagnostic between the
  two: it removes the CAV model's error and keeps the HDV prediction's, so the gap between the
  learned planner and the oracle can be split into the two.
- `KnownHdvDynamics`: its mirror, the CAV on the learned f_CAV and the HDVs' true futures, read
  off one copy of the true simulator per decision: what a perfect HDV predictor gives (`reactive`:
  one that reads an error perfectly once it shows, and cannot foresee it).
- `KnownDynamics`: both known at once; what it leaves to the oracle is the HDVs' reactions to the
  plan, and what it leaves to a search on the true simulator is the planner's search and cost.

Each is built from the planner's `dynamics` node (`conf/planner/dynamics/*.yaml`).
"""

from __future__ import annotations

import copy
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np

from pipeline.checks import PositiveInt, Rule, checked, one_of
from pipeline.planning.search import error_visible
from pipeline.predictors.predictor import Predictor
from pipeline.sim.actions import KEEP, action_controls, actuator_targets
from pipeline.sim.env import DT_S
from pipeline.sim.features import CONTROLS, STATE, STATE_FEATURES, STEERING, VELOCITY
from pipeline.sim.vehicles import ROLES, TRAFFIC


class ObservationWindow:
    """The last `window` observations, vehicle by vehicle, padded at the start like the training
    windows: a vehicle's first observed state repeated with zero commands.

    Rows are matched across steps by vehicle id (the env's `observed_ids`), so a scene whose
    HDVs come into and leave sensor range, or change order, stacks each vehicle's own past.
    `array()` is (w, V, 9) for the vehicles of the latest observation, in its row order (the
    CAV first). Without ids, row k is vehicle k at every step."""

    def __init__(self, window: int):
        self.window = window
        self._past: dict[int, deque] = {}
        self._ids: tuple[int, ...] = ()

    def reset(self, obs: np.ndarray, ids=None) -> None:
        self._past.clear()
        self.push(obs, ids)

    def push(self, obs: np.ndarray, ids=None) -> None:
        obs = np.asarray(obs, dtype=np.float64)
        ids = tuple(range(len(obs))) if ids is None else tuple(int(i) for i in ids)
        if len(ids) != len(obs):
            raise ValueError(f"{len(obs)} observation rows but {len(ids)} vehicle ids")
        for vehicle_id, row in zip(ids, obs):
            past = self._past.get(vehicle_id)
            if past is None:  # first seen: its padded past
                padded = row.copy()
                padded[CONTROLS] = 0.0
                past = self._past[vehicle_id] = deque([padded] * (self.window - 1), maxlen=self.window)
            past.append(row.copy())
        for gone in set(self._past) - set(ids):  # out of range: seen anew if it comes back
            del self._past[gone]
        self._ids = ids

    def array(self) -> np.ndarray:
        """(w, V, 9), oldest first."""
        return np.stack([np.stack(self._past[i]) for i in self._ids], axis=1)


@dataclass
class Scene:
    """What a planner knows at a decision, as data: the observation window (w, V, 9) in
    `OBS_FEATURES` order with the CAV in row 0, the y [m] of the low-y and high-y road edges,
    the scenario's constants (`ScenarioConfig`: friction, actuator limits, lane width), and the
    true environment (used only by `TrueDynamics` and `KnownEgoDynamics`)."""

    history: np.ndarray
    edges_y: tuple[float, float]
    scenario: object = None
    env: object = None

    @classmethod
    def observe(cls, env, history: np.ndarray) -> "Scene":
        return cls(history=history, edges_y=env.road_edges_y, scenario=env.scenario, env=env)

    @property
    def wheel(self) -> float:
        """The CAV's wheel position now (in [-1, 1]), where the plan's commands start."""
        return self.history[-1, 0, STEERING]


@dataclass
class Rollout:
    """Predicted states (P, B, H, V, 6); `crashed` (P, B, H) marks the steps at and after a
    collision (never for a learned model) and `valid` (P, B, H) the steps whose states count
    (False after a collision or the end of the episode); `controls` (B, H, 3), when the backend
    computed them, the commands after each action (`action_controls`), so that the agent need
    not compute them again."""

    states: np.ndarray
    crashed: np.ndarray
    valid: np.ndarray
    controls: np.ndarray | None = None

    @classmethod
    def of(cls, states: np.ndarray, controls: np.ndarray | None = None) -> "Rollout":
        mask = np.zeros(states.shape[:3], dtype=bool)
        return cls(states, crashed=mask, valid=~mask, controls=controls)


PROPAGATIONS = ("expectation", "ts1", "tsinf")
"""How particles are propagated through a stochastic model (PETS): the mean prediction, a member
drawn anew every step, or one member per particle for the whole horizon."""


def count_evaluations(dynamics, states: np.ndarray) -> None:
    """Add a rollout's network evaluations to `dynamics.evaluations`: with sampled particles
    (ts1, tsinf) each particle runs one member; one expected future (P = 1) runs every member."""
    particles, b, h = states.shape[:3]
    nets = particles if particles > 1 else getattr(dynamics, "members", 1)
    dynamics.evaluations += nets * b * h


@checked
class LearnedDynamics:
    """Rollouts through the learned predictors: `particles` futures per candidate, propagated as
    `propagation` says by predictors that are stochastic (ensembles); a deterministic predictor
    gives one future (P = 1), whatever is asked. The HDVs' particles are sampled too, and paired
    with the CAV's particle by particle. Every draw comes from `rng`."""

    def __init__(
        self,
        f_cav: Predictor,
        f_hdv: Predictor,
        scenario,
        rng: np.random.Generator,
        particles: PositiveInt = 1,
        propagation: Annotated[str, one_of(*PROPAGATIONS)] = "expectation",
    ):
        self.f_cav, self.f_hdv, self.scenario, self.rng = f_cav, f_hdv, scenario, rng
        self.particles, self.propagation = particles, propagation
        self.cav_step, self.hdv_step = f_cav.stepper(), f_hdv.stepper()
        self.members = getattr(f_cav, "members", 1)  # networks evaluated per prediction
        self.evaluations = 0

    @property
    def draws(self) -> bool:
        """Whether a rollout draws from the random stream: only particles sampled from an
        ensemble's members do (`ts1`, `tsinf`); a deterministic predictor, or the expectation,
        draws nothing."""
        return any(f.draws(self.propagation) for f in (self.f_cav, self.f_hdv))

    def prepare(self, scene: Scene) -> None:
        self.evaluations = 0
        history = scene.history
        self.cav_states = history[:, 0, STATE]  # (w, 6)
        # commands applied after each history step but the last: obs[k+1]'s control columns
        self.past_controls = history[1:, 0, CONTROLS]  # (w-1, 3)
        self._prepare_hdvs(history)

    def _prepare_hdvs(self, history: np.ndarray) -> None:
        """The wheel position and the HDVs' windows; their futures are predicted on demand."""
        self.wheel = history[-1, 0, STEERING]
        self.hdv_states = np.transpose(history[:, 1:, STATE], (1, 0, 2))  # (M, w, 6)
        self._hdv_future = {}

    def hdv_future(self, horizon: int) -> np.ndarray:
        """(P', M, H, 6) predicted HDV states, computed once per decision and horizon."""
        return np.swapaxes(self._hdv_by_step(horizon), 1, 2)

    def _hdv_by_step(self, horizon: int) -> np.ndarray:
        """`hdv_future` as (P', H, M, 6), kept step-major and contiguous: it is copied into every rollout."""
        if horizon not in self._hdv_future:
            future = self.f_hdv.rollout_particles(
                self.hdv_states, horizon=horizon, step=self.hdv_step, particles=self.particles, propagation=self.propagation, rng=self.rng
            )
            self._hdv_future[horizon] = np.ascontiguousarray(np.swapaxes(future, 1, 2))
        return self._hdv_future[horizon]

    def rollout(self, actions: np.ndarray) -> Rollout:
        b, h = actions.shape
        controls = action_controls(actions, self.wheel, self.scenario)  # (B, H, 3)
        cav = self.f_cav.rollout_particles(
            np.broadcast_to(self.cav_states, (b, *self.cav_states.shape)),
            np.broadcast_to(self.past_controls, (b, *self.past_controls.shape)),
            controls,
            step=self.cav_step,
            particles=self.particles,
            propagation=self.propagation,
            rng=self.rng,
        )  # (Pc, B, H, 6)
        return self._with_hdvs(cav, controls)

    def _with_hdvs(self, cav: np.ndarray, controls: np.ndarray) -> Rollout:
        """The rollout of CAV states (Pc, B, H, 6) under `controls` beside the HDV futures,
        particle by particle."""
        _, b, h, features = cav.shape
        hdv = self._hdv_by_step(h)  # (Ph, H, M, 6)
        states = np.empty((max(len(cav), len(hdv)), b, h, 1 + hdv.shape[2], features))
        states[:, :, :, 0] = cav
        states[:, :, :, 1:] = hdv[:, None]
        count_evaluations(self, states)
        return Rollout.of(states, controls)


class TrueDynamics:
    """Rollouts on copies of the true simulator: exactly what the episode would do (deterministic:
    one particle)."""

    evaluations = 0
    draws = False  # the copies step their own simulators

    def prepare(self, scene: Scene) -> None:
        self.env = scene.env
        self.evaluations = 0

    def rollout(self, actions: np.ndarray) -> Rollout:
        b, h = actions.shape
        first = self.env.state_matrix()[:, STATE]
        states = np.empty((1, b, h, *first.shape))
        crashed = np.zeros((1, b, h), dtype=bool)
        valid = np.zeros((1, b, h), dtype=bool)
        for i, seq in enumerate(actions):
            sim = copy.deepcopy(self.env)
            last = first
            for k, action in enumerate(seq):
                _, _, terminated, truncated, _ = sim.step(int(action))
                if terminated:
                    crashed[0, i, k:] = True
                    break
                last = sim.state_matrix()[:, STATE]
                states[0, i, k], valid[0, i, k] = last, True
                if truncated:
                    break
            states[0, i, ~valid[0, i]] = last  # defined values where nothing counts
        count_evaluations(self, states)
        return Rollout(states, crashed=crashed, valid=valid)


class KnownEgoDynamics(LearnedDynamics):
    """The CAV rolled out on copies of its own `SingleTrack` (yaw, side slip, yaw rate and
    actuator states included), driven by the same pedal and wheel targets as the env applies;
    the HDVs predicted by f_HDV as in `LearnedDynamics`. The CAV's states are built as the
    observation builds them: velocity and acceleration by backward differences of its position.

    Here the vehicle model is exact (it is the simulator's), so this is an upper bound on what a
    better CAV predictor can give; it needs the true env (`scene.env`) for the CAV alone."""

    def __init__(self, f_hdv: Predictor, scenario, rng: np.random.Generator):
        self.f_hdv, self.scenario, self.rng = f_hdv, scenario, rng
        self.particles, self.propagation = 1, "expectation"
        self.hdv_step = f_hdv.stepper()
        self.members = 1
        self.evaluations = 0

    @property
    def draws(self) -> bool:
        """Whether a rollout draws from the random stream: only the HDVs' predictor could."""
        return self.f_hdv.draws(self.propagation)

    def prepare(self, scene: Scene) -> None:
        self.evaluations = 0
        self._prepare_hdvs(scene.history)
        self.car = scene.env.vehicle.dynamics
        self.velocity0 = scene.env.state_matrix()[0, STATE][VELOCITY]  # as observed: a backward difference

    def rollout(self, actions: np.ndarray) -> Rollout:
        b, h = actions.shape
        sc = self.scenario
        controls = action_controls(actions, self.wheel, sc)  # (B, H, 3)
        steering, accel = actuator_targets(controls[..., 0], controls[..., 1], controls[..., 2], sc)
        positions = np.empty((b, h + 1, 2))
        for i in range(b):
            car = copy.deepcopy(self.car)
            positions[i, 0] = car.x, car.y
            for k in range(h):
                car.step(float(steering[i, k]), float(accel[i, k]), DT_S)
                positions[i, k + 1] = car.x, car.y
        velocity = np.diff(positions, axis=1) / DT_S  # (B, H, 2)
        previous = np.concatenate([np.broadcast_to(self.velocity0, (b, 1, 2)), velocity[:, :-1]], axis=1)
        cav = np.concatenate([positions[:, 1:], velocity, (velocity - previous) / DT_S], axis=-1)
        return self._with_hdvs(cav[None], controls)


def true_hdv_future(env, hdv_ids: list[int], horizon: int) -> np.ndarray:
    """(1, H, M, 6): the true states of the HDVs `hdv_ids` (state_matrix rows) after each of
    `horizon` steps of a copy of `env` in which the CAV keeps on (action KEEP) and collides with
    nothing, so that its own path does not end theirs. `env` is untouched."""
    sim = copy.deepcopy(env)
    sim.vehicle.collidable = False
    future = np.empty((1, horizon, len(hdv_ids), len(STATE_FEATURES)))
    for k in range(horizon):
        sim.step(KEEP)
        future[0, k] = sim.state_matrix()[hdv_ids][:, STATE]
    return future


HDV_ROLES = (*ROLES[1:], TRAFFIC)
KnownRoles = Annotated[
    list[str] | None,
    Rule(lambda v: v is None or (isinstance(v, Sequence) and not isinstance(v, str) and 0 < len(v) == len(set(v)) and set(v) <= set(HDV_ROLES)),
         f"be null (every HDV) or a list of distinct HDV roles from {HDV_ROLES}", numeric=False),
]  # fmt: skip


class _TrueHdvs:
    """The HDV side of `KnownHdvDynamics` and `KnownDynamics`: after the CAV side's `prepare`,
    futures from `true_hdv_future` (or, `reactive` and no error visible, the learned `_hdv_by_step`);
    with `known_roles`, the true futures of the HDVs of those roles only, f_HDV's for the others."""

    reactive: bool
    known_roles: list[str] | None

    def prepare(self, scene: Scene) -> None:
        super().prepare(scene)
        self.env = scene.env
        self.hdv_ids = list(scene.env.observed_ids[1:])  # the window's HDV rows, in order
        if len(self.hdv_ids) != scene.history.shape[1] - 1:
            raise ValueError(f"{scene.history.shape[1] - 1} HDVs in the window but {len(self.hdv_ids)} observed")
        self.known = not self.reactive or error_visible(self.env)
        roles = [self.env.road.vehicles[i].role for i in self.hdv_ids]
        self.predicted_rows = np.array([self.known_roles is not None and r not in self.known_roles for r in roles], dtype=bool)

    def _hdv_by_step(self, horizon: int) -> np.ndarray:
        """(P', H, M, 6) the true futures, f_HDV's in the rows `known_roles` leaves out (and
        every row while `reactive` sees no error)."""
        if not self.known:
            return super()._hdv_by_step(horizon)
        if horizon not in self._hdv_future:
            future = true_hdv_future(self.env, self.hdv_ids, horizon)
            if self.predicted_rows.any():
                learned = super()._hdv_by_step(horizon)  # caches f_HDV's future under `horizon`: replaced below
                future = np.ascontiguousarray(np.where(self.predicted_rows[None, None, :, None], learned, future))
            self._hdv_future[horizon] = future
        return self._hdv_future[horizon]


class KnownHdvDynamics(_TrueHdvs, LearnedDynamics):
    """The CAV on the learned f_CAV, as in `LearnedDynamics`; the HDVs' futures read off one copy
    of the true simulator per decision and horizon (`true_hdv_future`: the CAV keeps on and
    touches nothing). So the HDV rows are the observed drivers' true paths, scripted errors
    included and free of sensing noise, up to how they would react to what the CAV really does:
    an upper bound on what a better HDV predictor can give. It needs the true env (`scene.env`).

    `reactive`: the true futures only while an error is visible (`search.error_visible`: the
    at-fault driver moving laterally or braking hard), f_HDV's prediction before; what a
    predictor that reads an error perfectly once it shows, and cannot foresee it, gives (the
    calibration's `--reactive 0` search has the same knowledge). `known_roles`: the true futures
    of the HDVs of these roles only (`at_fault`, `lead`, `follower`, `traffic`), f_HDV's for the
    others; None, every HDV's: which drivers' futures the planner's gap is in."""

    def __init__(self, f_cav: Predictor, f_hdv: Predictor, scenario, rng: np.random.Generator, reactive: bool = False,
                 known_roles: KnownRoles = None):  # fmt: skip
        super().__init__(f_cav, f_hdv, scenario, rng)
        self.reactive = reactive
        self.known_roles = None if known_roles is None else list(known_roles)


class KnownDynamics(_TrueHdvs, KnownEgoDynamics):
    """Both sides known: the CAV as `KnownEgoDynamics` rolls it out (its exact vehicle model),
    the HDVs as `KnownHdvDynamics` reads them (`reactive` and `known_roles` alike). What is left
    between this and the oracle is the HDVs' reactions to the CAV's plan; between this and the
    learned planner, everything the models get wrong. So with `reactive`, the gap to the
    calibration's reactive search is the planner's own: its search and its cost."""

    def __init__(self, f_hdv: Predictor, scenario, rng: np.random.Generator, reactive: bool = False, known_roles: KnownRoles = None):
        super().__init__(f_hdv, scenario, rng)
        self.reactive = reactive
        self.known_roles = None if known_roles is None else list(known_roles)
