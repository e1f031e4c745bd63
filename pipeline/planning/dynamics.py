"""What an MPC planner rolls its candidate action sequences through.

Both backends implement `prepare(env, history)` once per decision and `cost(actions)`:
(B, H) action sequences -> (B,) discounted TTC costs, summed over the horizon.

- `LearnedDynamics`: the paper's f_CAV / f_HDV predictors. The HDV futures do not depend on
  the CAV's actions, so they are predicted once per decision; all B CAV rollouts run as one batch.
- `TrueDynamics`: copies of the true simulator (`copy.deepcopy` of the env), the oracle ceiling;
  a rollout that crashes costs `crash_cost` from that step on.
"""

from __future__ import annotations

import copy
from collections import deque

import numpy as np

from pipeline.planning.cost import TTCCost
from pipeline.predictors.predictor import Predictor
from pipeline.sim.actions import KEEP, action_controls
from pipeline.sim.env import CrashImminentEnv
from pipeline.sim.search import state_cost


class History:
    """The last `window` observations (4, 9), padded at the start like the training windows:
    the first state repeated with zero commands."""

    def __init__(self, window: int):
        self.window = window
        self._obs: deque = deque(maxlen=window)

    def reset(self, obs: np.ndarray) -> None:
        first = np.asarray(obs, dtype=np.float64).copy()
        padded = first.copy()
        padded[:, 6:9] = 0.0
        self._obs.clear()
        self._obs.extend([padded] * (self.window - 1) + [first])

    def push(self, obs: np.ndarray) -> None:
        self._obs.append(np.asarray(obs, dtype=np.float64).copy())

    def array(self) -> np.ndarray:
        """(w, 4, 9), oldest first."""
        return np.stack(self._obs)


def with_tail(actions: np.ndarray, tail_steps: int) -> np.ndarray:
    """(B, H) -> (B, H + tail): the plan followed by keep/keep (pedals off, wheel held)."""
    if tail_steps == 0:
        return actions
    return np.concatenate([actions, np.full((len(actions), tail_steps), KEEP, dtype=actions.dtype)], axis=1)


class LearnedDynamics:
    """`tail_steps` > 0 scores each plan over H + tail steps, the tail being keep/keep: the
    consequences of where the plan leaves the CAV, without more sampled actions."""

    def __init__(self, f_cav: Predictor, f_hdv: Predictor, cost: TTCCost, discount: float, scenario, tail_steps: int = 0):
        self.f_cav, self.f_hdv, self.cost, self.discount, self.scenario = f_cav, f_hdv, cost, discount, scenario
        self.tail_steps = tail_steps
        self.cav_step, self.hdv_step = f_cav.stepper(), f_hdv.stepper()

    def prepare(self, env: CrashImminentEnv, history: np.ndarray) -> None:
        """history: (w, 4, 9) observations, oldest first."""
        self.cav_states = history[:, 0, :6]  # (w, 6)
        # commands applied after each history step but the last: obs[k+1]'s control columns
        self.past_controls = history[1:, 0, 6:9]  # (w-1, 3)
        self.wheel = history[-1, 0, 7]
        self.hdv_states = np.transpose(history[:, 1:, :6], (1, 0, 2))  # (M, w, 6)
        self.edges_y = env.road_edges_y
        self._hdv_future = {}

    def hdv_future(self, horizon: int) -> np.ndarray:
        """(M, H, 6) predicted HDV states, computed once per decision and horizon."""
        if horizon not in self._hdv_future:
            self._hdv_future[horizon] = self.f_hdv.rollout(self.hdv_states, horizon=horizon, step=self.hdv_step)
        return self._hdv_future[horizon]

    def cost_of(self, actions: np.ndarray) -> np.ndarray:
        actions = with_tail(actions, self.tail_steps)
        b, h = actions.shape
        controls = action_controls(actions, self.wheel, self.scenario)  # (B, H, 3)
        cav = self.f_cav.rollout(
            np.broadcast_to(self.cav_states, (b, *self.cav_states.shape)),
            np.broadcast_to(self.past_controls, (b, *self.past_controls.shape)),
            controls,
            step=self.cav_step,
        )  # (B, H, 6)
        hdv = self.hdv_future(h)  # (M, H, 6)
        step_costs = self.cost(
            cav[..., 0:2], cav[..., 2:4], np.swapaxes(hdv[..., 0:2], 0, 1)[None], np.swapaxes(hdv[..., 2:4], 0, 1)[None], self.edges_y
        )  # (B, H)
        return step_costs @ (self.discount ** np.arange(h))


class TrueDynamics:
    def __init__(self, cost: TTCCost, discount: float, crash_cost: float = 1e6, tail_steps: int = 0):
        self.cost, self.discount, self.crash_cost, self.tail_steps = cost, discount, crash_cost, tail_steps

    def prepare(self, env: CrashImminentEnv, history: np.ndarray) -> None:
        self.env = env

    def cost_of(self, actions: np.ndarray) -> np.ndarray:
        actions = with_tail(actions, self.tail_steps)
        costs = np.zeros(len(actions))
        for i, seq in enumerate(actions):
            sim = copy.deepcopy(self.env)
            for k, action in enumerate(seq):
                _, _, terminated, truncated, _ = sim.step(int(action))
                if terminated:
                    costs[i] += self.crash_cost * (len(seq) - k)
                    break
                costs[i] += self.discount**k * state_cost(sim, self.cost)
                if truncated:
                    break
        return costs
