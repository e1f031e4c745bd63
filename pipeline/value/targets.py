"""What each recorded state went on to cost: the value's training targets, from transition buffers.

For the CAV's state at step t of an episode ending at step T (its last row),

    remaining_t = sum_{k = t+1}^{T} gamma^(k-t-1) c_k  +  crash_cost gamma^(T-t-1) [the episode crashed]

where c_k is the planner's own per-step cost of step k's recorded scene: the objective's
discounted terms (`planner.cost.terms`: TTC, road edges, envelope...) with their weights, as the
planner scores a predicted step. The sum is kept in two parts, `step_cost` and `crash` (the
discounted crash indicator, in [0, 1]), which the network learns as two heads. Steps from 0 to
T - 1 are kept (the last one has nothing left to cost). This is Monte Carlo policy evaluation:
the value of a state under the policies that drove the recorded episodes.

Each row also keeps its transition, for fitted Q (`value.kind=fitted_q`): the action taken at t,
the cost c_{t+1} of the step it led to, the row of state t+1 (-1 when t+1 is the episode's last
state) and whether the episode crashed at t+1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.planning.dynamics import Scene
from pipeline.planning.objective import Objective, Predicted
from pipeline.sim.env import N_LANES
from pipeline.sim.features import CONTROL_FEATURES, STATE_FEATURES
from pipeline.value.features import value_features

FAR_M = 1.0e4  # [m] ahead of the CAV, at its velocity: where a padding row sits (it costs nothing)


@dataclass
class Targets:
    """One row per kept CAV state: features (N, F), the two parts of the remaining cost (N,),
    the episode of each row (N,) for episode-wise splits, and its transition (N,) each: `action`
    taken there, `next_cost` (the step cost of the state it led to), `next_row` (that state's
    row, -1 if it ended the episode) and `next_crash` (1 if the episode crashed there)."""

    features: np.ndarray
    step_cost: np.ndarray
    crash: np.ndarray
    episode: np.ndarray
    action: np.ndarray
    next_cost: np.ndarray
    next_row: np.ndarray
    next_crash: np.ndarray

    FIELDS = ("features", "step_cost", "crash", "episode", "action", "next_cost", "next_row", "next_crash")

    def remaining(self, crash_cost: float) -> np.ndarray:
        """(N,) the realised remaining cost."""
        return self.step_cost + crash_cost * self.crash

    def subset(self, mask: np.ndarray) -> "Targets":
        """The rows of `mask`, which keeps or drops whole episodes (an episode-wise split), with
        `next_row` renumbered to the kept rows."""
        mask = np.asarray(mask, dtype=bool)
        renumber = np.cumsum(mask) - 1
        following = self.next_row[mask]
        if not mask[following[following >= 0]].all():
            raise ValueError("a subset of value targets must keep whole episodes (a state kept whose next state is not)")
        next_row = np.where(following >= 0, renumber[np.maximum(following, 0)], -1)
        return Targets(*(getattr(self, f)[mask] for f in self.FIELDS[:-2]), next_row, self.next_crash[mask])

    @classmethod
    def concatenate(cls, parts: list["Targets"]) -> "Targets":
        """Rows of `parts` in order, `next_row` offset to the joined rows."""
        offsets = np.cumsum([0] + [len(p.episode) for p in parts[:-1]])
        next_rows = [np.where(p.next_row >= 0, p.next_row + o, -1) for p, o in zip(parts, offsets)]
        joined = {f: np.concatenate([getattr(p, f) for p in parts]) for f in cls.FIELDS if f != "next_row"}
        return cls(**joined, next_row=np.concatenate(next_rows))


def road_edges_y(scenario) -> tuple[float, float]:
    """y [m] of the low-y and high-y road edge lines of the scenario's road."""
    w = scenario.lane_width_m
    return (-w / 2, (N_LANES - 0.5) * w)


def episode_scene(episode: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One episode's rows -> states (T+1, V, 6) (the CAV in row 0, HDVs by vehicle id; a step
    that did not observe an HDV holds a padding row far ahead), present (T+1, V-1), and the CAV's
    commands (T+1, 3) (row t: those after its action at step t)."""
    steps = episode["step"].to_numpy()
    first = int(steps.min())
    n_steps = int(steps.max()) - first + 1
    is_cav = (episode["role"] == "cav").to_numpy()
    hdv_ids = np.unique(episode["vehicle_id"].to_numpy()[~is_cav])
    column = np.zeros(len(episode), dtype=int)
    column[~is_cav] = 1 + np.searchsorted(hdv_ids, episode["vehicle_id"].to_numpy()[~is_cav])
    states = np.full((n_steps, 1 + len(hdv_ids), len(STATE_FEATURES)), np.nan)
    states[steps - first, column] = episode[list(STATE_FEATURES)].to_numpy(dtype=np.float64)
    present = ~np.isnan(states[:, 1:, 0])
    cav = states[:, 0]
    pad = np.concatenate([cav[:, :1] + FAR_M, cav[:, 1:4], np.zeros((n_steps, 2))], axis=1)  # x ahead, same y and velocity
    states[:, 1:] = np.where(present[..., None], states[:, 1:], pad[:, None])
    controls = np.zeros((n_steps, len(CONTROL_FEATURES)))
    controls[steps[is_cav] - first] = episode.loc[is_cav, list(CONTROL_FEATURES)].to_numpy(dtype=np.float64)
    return states, present, controls


def step_costs(objective: Objective, states: np.ndarray, commands: np.ndarray, actions: np.ndarray, scene: Scene) -> np.ndarray:
    """(T,) the objective's discounted terms, weighted, at each recorded step: states (T, V, 6),
    commands (T, 3) that led to each state, actions (T,) that gave them."""
    predicted = Predicted(states[None, None], actions[None], np.zeros((1, 1, len(states)), dtype=bool), scene, commands[None])
    cost = np.zeros(len(states))
    for term in objective.terms.values():
        if term.discounted:
            cost += term.weight * term(predicted)[0, 0]
    return cost


def discounted_from_next(values: np.ndarray, gamma: float) -> np.ndarray:
    """(T,) -> (T,): out[t] = sum_{k > t} gamma^(k-t-1) values[k] (0 at the last step)."""
    out = np.zeros(len(values))
    acc = 0.0
    for t in range(len(values) - 2, -1, -1):
        acc = values[t + 1] + gamma * acc
        out[t] = acc
    return out


def episode_targets(episode: pd.DataFrame, objective: Objective, scenario, *, gamma: float, vehicles: int) -> Targets:
    """The kept rows (every step but the last) of one episode."""
    states, present, controls = episode_scene(episode)
    edges = road_edges_y(scenario)
    led_to = np.concatenate([np.zeros((1, controls.shape[1])), controls[:-1]])  # the commands that led to each state
    cav = episode[episode["role"] == "cav"].sort_values("step")
    actions = np.concatenate([[4], np.clip(cav["action"].to_numpy()[:-1], 0, 8)]).astype(int)  # the action that led to each state
    scene = Scene(history=np.zeros((1, 1, 9)), edges_y=edges, scenario=scenario)
    cost = step_costs(objective, states, led_to, actions, scene)
    crashed = bool(cav["collision"].iloc[-1])
    last = len(states) - 1
    crash = gamma ** (last - 1 - np.arange(last + 1)) * crashed
    features = value_features(states, led_to[:, CONTROL_FEATURES.index("steering")], edges, vehicles, present)
    keep = slice(0, last)
    episode_id = np.full(last, int(episode["episode"].iloc[0]))
    rows = np.arange(last)
    next_row = np.where(rows + 1 < last, rows + 1, -1)
    next_crash = ((rows + 1 == last) & crashed).astype(float)
    return Targets(features[keep], discounted_from_next(cost, gamma)[keep], crash[keep], episode_id,
                   actions[1:], cost[1:], next_row, next_crash)  # fmt: skip


def buffer_targets(frame: pd.DataFrame, objective: Objective, scenario, *, gamma: float, vehicles: int) -> Targets:
    """Every episode of a buffer frame (`pipeline.data.buffer`), concatenated."""
    parts = [episode_targets(ep, objective, scenario, gamma=gamma, vehicles=vehicles)
             for _, ep in frame.sort_values(["episode", "step", "vehicle_id"]).groupby("episode", sort=True)]  # fmt: skip
    parts = [p for p in parts if len(p.episode)]
    if not parts:
        raise ValueError("no episode with at least two steps to learn a value from")
    return Targets.concatenate(parts)
