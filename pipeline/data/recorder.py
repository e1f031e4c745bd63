"""Turn the steps of episodes into buffer rows (the schema of `pipeline.data.buffer`)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from pipeline.sim import ROLES, STATE_FEATURES


class EpisodeRecorder:
    """Collects observations and CAV actions, one episode at a time.

    Call `start(obs, ...)` after reset, `step(action, next_obs)` after each env step and
    `end(collision)` when the episode is over; `frame()` returns all rows so far. The CAV is row
    0 of every observation; `ids` and `roles` name the rows (the env's `info["vehicle_ids"]`,
    `info["roles"]`), which may differ from step to step as vehicles come into sensor range and
    change order. Without them the rows are the scenario's ROLES, in that order.
    """

    def __init__(self) -> None:
        self._frames: list[pd.DataFrame] = []
        self._episode = -1

    def start(
        self,
        obs: np.ndarray,
        *,
        seed: int,
        family: str,
        speed: float,
        scenario_params: dict | None = None,
        ids=None,
        roles=None,
    ) -> None:
        """`scenario_params`: the reset's `info["scenario_params"]` (stored as JSON per row)."""
        self._episode += 1
        self._obs: list[np.ndarray] = []
        self._ids: list[np.ndarray] = []
        self._roles: list[np.ndarray] = []
        self._actions: list[int] = []
        self._meta = (seed, family, float(speed), json.dumps(scenario_params or {}, sort_keys=True))
        self._push(obs, ids, roles)

    def _push(self, obs, ids, roles) -> None:
        obs = np.asarray(obs, dtype=np.float64).copy()
        n = len(obs)
        if ids is None:
            ids, roles = range(n), ROLES[:n]
        if len(ids) != n or len(roles) != n:
            raise ValueError(f"{n} observation rows but {len(ids)} ids and {len(roles)} roles")
        self._obs.append(obs)
        self._ids.append(np.asarray(ids, dtype=np.int32))
        self._roles.append(np.asarray(roles, dtype=object))

    def step(self, action: int, next_obs: np.ndarray, *, ids=None, roles=None) -> None:
        self._actions.append(int(action))
        self._push(next_obs, ids, roles)

    def end(self, collision: str | None) -> None:
        counts = np.array([len(o) for o in self._obs])  # rows per step
        n_steps, total = len(self._obs), int(counts.sum())
        first_row = np.r_[0, np.cumsum(counts)[:-1]]  # the CAV's row of each step
        obs = np.concatenate(self._obs)  # (total, 9)
        seed, family, speed, params = self._meta
        controls = np.zeros((total, 3))
        cav = obs[first_row]
        controls[first_row[:-1]] = cav[1:, 6:9]  # commands resulting from the action at t
        controls[first_row[-1]] = cav[-1, 6:9]
        actions = np.full(total, -1, dtype=np.int16)
        actions[first_row[:-1]] = self._actions
        collisions = np.full(total, "", dtype=object)
        collisions[first_row[-1] :] = collision or ""
        data = {
            "episode": np.full(total, self._episode, dtype=np.int64),
            "seed": np.full(total, seed, dtype=np.int64),
            "family": np.full(total, family, dtype=object),
            "speed": np.full(total, speed),
            "step": np.repeat(np.arange(n_steps, dtype=np.int32), counts),
            "vehicle_id": np.concatenate(self._ids),
            "role": np.concatenate(self._roles),
        }
        for k, name in enumerate(STATE_FEATURES):
            data[name] = obs[:, k]
        data["action"] = actions
        for k, name in enumerate(("throttle", "steering", "brake")):
            data[name] = controls[:, k]
        data["collision"] = collisions
        data["scenario_params"] = np.full(total, params, dtype=object)
        self._frames.append(pd.DataFrame(data))

    def frame(self) -> pd.DataFrame:
        if not self._frames:
            from pipeline.data.buffer import COLUMNS

            return pd.DataFrame({c: [] for c in COLUMNS})
        return pd.concat(self._frames, ignore_index=True)
