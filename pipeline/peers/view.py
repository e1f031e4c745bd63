"""The fixed-size view a model-free agent sees of the env's observation.

The env observes `(1 + K, 9)` rows (`OBS_FEATURES`: the CAV, then the K HDVs in sensor range,
nearest first; K varies), a gymnasium `Sequence` space that stable-baselines3 cannot buffer.
`FixedView` turns it into one float32 vector of fixed length, as highway-env's Kinematics
observation does (N nearest vehicles, padded, a presence column, relative to the ego vehicle):

- the CAV (`CAV_FEATURES`): its distances to the two road edge lines, its velocity, its
  acceleration (each divided by a scale, below) and its commands (throttle, steering, brake as
  they are, in [0, 1] and [-1, 1]);
- then `vehicles` rows of `HDV_FEATURES` for the nearest HDVs: presence (1, or 0 for a padding
  row, whose other entries are 0), position, velocity and acceleration relative to the CAV.

The CAV's own x is left out (the road's start is arbitrary). Every entry is clipped to
[-CLIP, CLIP]. The same function serves training (`pipeline.peers.envs`) and driving
(`pipeline.peers.policy`), so a policy sees in plan_eval what it saw in training.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import ConfigError
from pipeline.sim.features import ACCELERATION, CONTROLS, OBS_FEATURES, POSITION, VELOCITY

VERSION = "fixed-view/1"
"""Changes whenever the layout or the scales below change: a policy trained on another view is refused."""

POSITION_SCALE_M = 50.0  # [m] along the road
LATERAL_SCALE_M = 4.0  # [m] across the road (a lane width)
SPEED_SCALE_MPS = 25.0  # [m/s] the CAV's own speed
REL_SPEED_SCALE_MPS = 10.0  # [m/s] relative speeds
ACCEL_SCALE_MPS2 = 10.0  # [m/s^2] (about mu g)
CLIP = 10.0

CAV_FEATURES = ("edge_low_m", "edge_high_m", "vx", "vy", "ax", "ay", "throttle", "steering", "brake")
HDV_FEATURES = ("present", "dx", "dy", "dvx", "dvy", "ax", "ay")
MAX_VEHICLES = 64


@dataclass(frozen=True)
class FixedView:
    """`vehicles`: the number of HDV rows (the nearest that many; fewer are padded)."""

    vehicles: int

    def __post_init__(self) -> None:
        if not (isinstance(self.vehicles, int) and not isinstance(self.vehicles, bool) and 1 <= self.vehicles <= MAX_VEHICLES):
            raise ConfigError(f"peer.vehicles: must be an integer in [1, {MAX_VEHICLES}], got {self.vehicles!r}")

    @property
    def size(self) -> int:
        return len(CAV_FEATURES) + self.vehicles * len(HDV_FEATURES)

    def __call__(self, obs: np.ndarray, edges_y: tuple[float, float]) -> np.ndarray:
        """obs (1 + K, 9) in OBS_FEATURES order, nearest HDV first; edges_y: the y [m] of the
        low-y and high-y road edge lines -> (size,) float32."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] != len(OBS_FEATURES) or len(obs) < 1:
            raise ValueError(f"observation must be (1 + K, {len(OBS_FEATURES)}) rows, got shape {obs.shape}")
        cav, hdvs = obs[0], obs[1 : 1 + self.vehicles]
        y = cav[POSITION][1]
        own = np.concatenate(
            [
                [(y - edges_y[0]) / LATERAL_SCALE_M, (edges_y[1] - y) / LATERAL_SCALE_M],
                cav[VELOCITY] / SPEED_SCALE_MPS,
                cav[ACCELERATION] / ACCEL_SCALE_MPS2,
                cav[CONTROLS],
            ]
        )
        rows = np.zeros((self.vehicles, len(HDV_FEATURES)))
        k = len(hdvs)
        if k:
            rel = hdvs[:, POSITION] - cav[POSITION]
            rows[:k, 0] = 1.0
            rows[:k, 1] = rel[:, 0] / POSITION_SCALE_M
            rows[:k, 2] = rel[:, 1] / LATERAL_SCALE_M
            rows[:k, 3:5] = (hdvs[:, VELOCITY] - cav[VELOCITY]) / REL_SPEED_SCALE_MPS
            rows[:k, 5:7] = hdvs[:, ACCELERATION] / ACCEL_SCALE_MPS2
        out = np.concatenate([own, rows.ravel()])
        return np.clip(out, -CLIP, CLIP).astype(np.float32)

    def spec(self) -> dict:
        """What a saved policy records of its view (checked on load)."""
        return {"version": VERSION, "vehicles": self.vehicles, "size": self.size}
