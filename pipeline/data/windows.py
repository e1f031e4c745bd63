"""Training and evaluation samples from a buffer: R_CAV (X_t, A_t, X_t+1), R_HDV (X_t, X_t+1).

Samples come from consecutive steps of one (episode, vehicle_id): a vehicle that leaves sensor
range and comes back is two runs of steps, never one sample across the gap.

A sample at step t of one vehicle holds its states X[t-w+1..t] (w x 6), for the CAV the
commands C[t-w+1..t] (w x 3; C[t] belongs to the action taken at t), and the targets
X[t+1..t+H] (H = 1 for a one-step loss; `predictor.loss_steps` for the rollout loss). Windows
that start before step 0 repeat the first state with zero commands (the CAV's commands before
its first action); the planner pads the same way. With `partial=True` every step with a
successor is a sample and `valid` marks which of its H targets exist (the last steps before an
episode ends, often the crash itself, are kept for the one-step term).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.sim import CONTROL_FEATURES, STATE_FEATURES


@dataclass
class Windows:
    states: np.ndarray  # (N, w, 6) float64
    controls: np.ndarray | None  # (N, w, 3) float64 commands C[t-w+1..t]; CAV only
    future_controls: np.ndarray | None  # (N, H, 3) commands C[t..t+H-1]; CAV only
    targets: np.ndarray  # (N, H, 6) states X[t+1..t+H]
    episode: np.ndarray  # (N,) int64
    step: np.ndarray  # (N,) t
    valid: np.ndarray | None = None  # (N, H) bool: target k exists (None: all do)

    @property
    def target(self) -> np.ndarray:
        """(N, 6): the next state X[t+1]."""
        return self.targets[:, 0]

    def __len__(self) -> int:
        return len(self.targets)

    def subset(self, mask: np.ndarray) -> "Windows":
        pick = lambda a: None if a is None else a[mask]  # noqa: E731
        return Windows(
            self.states[mask],
            pick(self.controls),
            pick(self.future_controls),
            self.targets[mask],
            self.episode[mask],
            self.step[mask],
            pick(self.valid),
        )


def build_windows(df: pd.DataFrame, window: int, agent: str, horizon: int = 1, partial: bool = False) -> Windows:
    """Samples of the CAV (`agent="cav"`, with commands) or of every HDV (`agent="hdv"`),
    at every step t that has `horizon` successors in its run of steps; with `partial`, at
    every step that has one, the missing targets (and their commands) repeating the run's last
    and marked in `valid`."""
    if agent not in ("cav", "hdv"):
        raise ValueError(f"agent must be 'cav' or 'hdv', got {agent!r}")
    rows = df[df["role"] == "cav"] if agent == "cav" else df[df["role"] != "cav"]
    rows = rows.sort_values(["episode", "vehicle_id", "step"], kind="stable")
    states_all = rows[list(STATE_FEATURES)].to_numpy(dtype=np.float64, copy=True)
    controls_all = rows[list(CONTROL_FEATURES)].to_numpy(dtype=np.float64, copy=True)
    episode_all = rows["episode"].to_numpy(dtype=np.int64, copy=True)
    vehicle_all = rows["vehicle_id"].to_numpy(copy=True)
    step_all = rows["step"].to_numpy(copy=True)

    # a sample never spans a gap: a vehicle out of sensor range for some steps starts anew
    key_change = np.r_[True, (np.diff(episode_all) != 0) | (np.diff(vehicle_all) != 0) | (np.diff(step_all) != 1)]
    starts = np.flatnonzero(key_change)
    ends = np.r_[starts[1:], len(rows)]
    past = np.arange(-window + 1, 1)
    ahead = np.arange(1, horizon + 1)
    need = 1 if partial else horizon  # successors a sample needs
    t_list, first_list, last_list = [], [], []
    for s, e in zip(starts, ends):
        if e - s > need:
            t = np.arange(s, e - need)
            t_list.append(t)
            first_list.append(np.full(len(t), s))
            last_list.append(np.full(len(t), e - 1))
    if not t_list:
        t = first = last = np.zeros(0, dtype=np.int64)
    else:
        t, first, last = np.concatenate(t_list), np.concatenate(first_list), np.concatenate(last_list)
    raw = t[:, None] + past[None, :]
    hist = np.maximum(raw, first[:, None])  # (N, w)
    before_start = raw < first[:, None]
    wanted = t[:, None] + ahead[None, :]  # (N, H)
    fut = np.minimum(wanted, last[:, None])
    cav = agent == "cav"
    return Windows(
        states=states_all[hist].reshape(len(t), window, len(STATE_FEATURES)),
        controls=np.where(before_start[..., None], 0.0, controls_all[hist]).reshape(len(t), window, 3) if cav else None,
        future_controls=controls_all[fut - 1].reshape(len(t), horizon, 3) if cav else None,
        targets=states_all[fut].reshape(len(t), horizon, len(STATE_FEATURES)),
        episode=episode_all[t],
        step=step_all[t],
        valid=(wanted <= last[:, None]) if partial else None,
    )


def split_by_episode(w: Windows, val_fraction: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(train, validation) episode ids: whole episodes on one side, at least one on each."""
    episodes = np.unique(w.episode)
    if len(episodes) < 2:
        raise ValueError(f"need at least 2 episodes for a validation split by episode, got {len(episodes)}")
    n_val = min(max(1, int(round(val_fraction * len(episodes)))), len(episodes) - 1)
    val = np.sort(rng.choice(episodes, size=n_val, replace=False))
    return np.setdiff1d(episodes, val), val
