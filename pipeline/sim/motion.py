"""Physical figures computed from recorded motion (never from commanded values).

The recorded velocities are finite differences of recorded positions (`CrashImminentEnv`'s
observation), so the accelerations here are what the vehicle actually did, whatever its
controls asked for.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.sim.dynamics import G_MPS2
from pipeline.sim.env import DT_S


def step_accelerations_mps2(transitions: pd.DataFrame, role: str = "cav", dt_s: float = DT_S) -> np.ndarray:
    """(N,) combined acceleration [m/s^2] of `role` on every recorded step: |v_k - v_(k-1)| / dt
    within each episode, from the `vx`, `vy` columns.

    A step that ends in a collision is left out: there highway-env moves the vehicles by its
    impact response, a contact force, not the tyres'.
    """
    rows = transitions[transitions["role"] == role].sort_values(["episode", "step"])
    velocity = rows[["vx", "vy"]].to_numpy(dtype=np.float64)
    episode = rows["episode"].to_numpy()
    collided = rows["collision"].astype(str).to_numpy() != ""
    change = np.linalg.norm(np.diff(velocity, axis=0), axis=1) / dt_s
    keep = (episode[1:] == episode[:-1]) & ~collided[1:]
    return change[keep]


def cav_acceleration_metrics(transitions: pd.DataFrame, friction_coefficient: float) -> dict:
    """`cav_peak_accel_mps2`: the CAV's largest combined acceleration over all episodes;
    `cav_accel_over_limit_steps`: its steps above mu * g."""
    accel = step_accelerations_mps2(transitions, "cav")
    return {
        "cav_peak_accel_mps2": float(accel.max()) if accel.size else 0.0,
        "cav_accel_over_limit_steps": int((accel > friction_coefficient * G_MPS2).sum()),
    }
