"""Turn the steps of episodes into buffer rows (the schema of `pipeline.data.buffer`)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from pipeline.sim import ROLES, STATE_FEATURES


class EpisodeRecorder:
    """Collects observations and CAV actions, one episode at a time.

    Call `start(obs, ...)` after reset, `step(action, next_obs)` after each env step and
    `end(collision)` when the episode is over; `frame()` returns all rows so far.
    """

    def __init__(self) -> None:
        self._frames: list[pd.DataFrame] = []
        self._episode = -1

    def start(
        self, obs: np.ndarray, *, seed: int, family: str, speed: float, scenario_params: dict | None = None
    ) -> None:
        """`scenario_params`: the reset's `info["scenario_params"]` (stored as JSON per row)."""
        self._episode += 1
        self._obs = [np.asarray(obs, dtype=np.float64).copy()]
        self._actions: list[int] = []
        self._meta = (seed, family, float(speed), json.dumps(scenario_params or {}, sort_keys=True))

    def step(self, action: int, next_obs: np.ndarray) -> None:
        self._actions.append(int(action))
        self._obs.append(np.asarray(next_obs, dtype=np.float64).copy())

    def end(self, collision: str | None) -> None:
        obs = np.stack(self._obs)  # (T+1, V, 9)
        n_steps, n_vehicles, _ = obs.shape
        seed, family, speed, params = self._meta
        states = obs[:, :, :6]
        controls = np.zeros((n_steps, n_vehicles, 3))
        controls[:-1, 0] = obs[1:, 0, 6:9]  # commands resulting from the action at t
        controls[-1, 0] = obs[-1, 0, 6:9]
        actions = np.full((n_steps, n_vehicles), -1, dtype=np.int16)
        actions[:-1, 0] = self._actions
        collisions = np.full((n_steps, n_vehicles), "", dtype=object)
        collisions[-1, :] = collision or ""
        flat = lambda a: a.reshape(n_steps * n_vehicles, *a.shape[2:])  # noqa: E731
        data = {
            "episode": np.full(n_steps * n_vehicles, self._episode, dtype=np.int64),
            "seed": np.full(n_steps * n_vehicles, seed, dtype=np.int64),
            "family": np.full(n_steps * n_vehicles, family, dtype=object),
            "speed": np.full(n_steps * n_vehicles, speed),
            "step": np.repeat(np.arange(n_steps, dtype=np.int32), n_vehicles),
            "vehicle_id": np.tile(np.arange(n_vehicles, dtype=np.int32), n_steps),
            "role": np.tile(np.array(ROLES, dtype=object), n_steps),
        }
        for k, name in enumerate(STATE_FEATURES):
            data[name] = flat(states[..., k])
        data["action"] = flat(actions)
        for k, name in enumerate(("throttle", "steering", "brake")):
            data[name] = flat(controls[..., k])
        data["collision"] = flat(collisions)
        data["scenario_params"] = np.full(n_steps * n_vehicles, params, dtype=object)
        self._frames.append(pd.DataFrame(data))

    def frame(self) -> pd.DataFrame:
        if not self._frames:
            from pipeline.data.buffer import COLUMNS

            return pd.DataFrame({c: [] for c in COLUMNS})
        return pd.concat(self._frames, ignore_index=True)
