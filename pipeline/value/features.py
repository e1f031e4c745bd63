"""The value's view of one scene state: a fixed-size, CAV-relative feature vector.

    value_features(states (..., V, 6), wheel (...), edges_y) -> (..., F)

F = 7 + 5 x `vehicles`: the CAV's distance to the low-y and high-y road edges [m], its velocity
[m/s] and acceleration [m/s^2], its wheel position [-1, 1]; then the `vehicles` nearest HDVs
(centre to centre), nearest first, each as its position and velocity relative to the CAV and a
presence flag (an absent slot is all zeros). V counts the CAV (row 0) and any number of HDVs,
so the same function reads a recorded step and a planner's predicted end states.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.features import ACCELERATION, POSITION, STATE_FEATURES, VELOCITY

CAV_FEATURES = ("gap_low_edge_m", "gap_high_edge_m", "vx", "vy", "ax", "ay", "wheel")
HDV_FEATURES = ("dx", "dy", "dvx", "dvy", "present")


def feature_names(vehicles: int) -> list[str]:
    """The names of the F columns, in order (recorded in the artifact and checked on load)."""
    return list(CAV_FEATURES) + [f"hdv{k}_{name}" for k in range(vehicles) for name in HDV_FEATURES]


def value_features(states: np.ndarray, wheel: np.ndarray, edges_y: tuple[float, float], vehicles: int,
                   present: np.ndarray | None = None) -> np.ndarray:
    """(..., V, 6) states in `STATE_FEATURES` order (the CAV in row 0) and (...) wheel positions
    -> (..., 7 + 5 vehicles) features. `present` (..., V - 1) marks the HDV rows that hold a
    vehicle (padding rows of a recorded step do not); default: all."""
    if states.shape[-1] != len(STATE_FEATURES):
        raise ValueError(f"states must end in the {len(STATE_FEATURES)} features {STATE_FEATURES}, got shape {states.shape}")
    cav, hdv = states[..., 0, :], states[..., 1:, :]
    y = cav[..., STATE_FEATURES.index("y")]
    own = np.concatenate(
        [(y - edges_y[0])[..., None], (edges_y[1] - y)[..., None], cav[..., VELOCITY], cav[..., ACCELERATION],
         np.broadcast_to(wheel, y.shape)[..., None]], axis=-1,
    )  # fmt: skip
    rel_pos = hdv[..., POSITION] - cav[..., None, POSITION]
    rel_vel = hdv[..., VELOCITY] - cav[..., None, VELOCITY]
    present = np.ones(rel_pos.shape[:-1], dtype=bool) if present is None else np.broadcast_to(present, rel_pos.shape[:-1])
    distance = np.where(present, np.hypot(rel_pos[..., 0], rel_pos[..., 1]), np.inf)
    order = np.argsort(distance, axis=-1, kind="stable")[..., :vehicles]
    slots = np.concatenate([rel_pos, rel_vel, np.ones(rel_pos.shape[:-1] + (1,))], axis=-1) * present[..., None]
    slots = np.take_along_axis(slots, order[..., None], axis=-2)  # (..., min(M, vehicles), 5)
    missing = vehicles - slots.shape[-2]
    if missing:
        slots = np.concatenate([slots, np.zeros(slots.shape[:-2] + (missing, len(HDV_FEATURES)))], axis=-2)
    return np.concatenate([own, slots.reshape(*slots.shape[:-2], -1)], axis=-1)
