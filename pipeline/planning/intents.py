"""Intent hypotheses: what a driver alongside might do next, added to the predicted futures.

A predictor of the HDVs, f(X), sees a lane change only once it has begun. In the suite's
side, `double` and `drift` families the errant driver starts at a random time, and the one
escape often has to begin before that (a brake needs 0.3 s to build up): the oracle's rollouts
replay the scripted future and know the timing, a causal planner cannot (README, "What is left
in `double`"). A careful human driver hedges instead: a car alongside in the next lane might
come over.

`with_intents` adds, for each HDV in an adjacent lane (lateral offset from the CAV between
`ADJACENT_MIN_M` and `ADJACENT_MAX_M`) within `range_m` of the CAV along the road, one particle
in which that driver, and only that one, starts a cosine lane change towards the CAV's current
y now, lasting `duration_s`, on top of the predicted future (its predicted longitudinal motion
kept). The nominal future keeps weight 1 - `probability`; the K hypotheses share `probability`
equally. The agent aggregates the particles' costs with these weights (`planner.risk=mean`) or
takes the worst (`max`; `cvar` over the weighted particles is not defined here and refused).

`boxed` says when hedging is worth its price (`planner.intent_when=boxed`): only when the CAV
has no free lane beside it, so that a driver coming over leaves it nowhere to go sideways and
the escape has to start early, along its lane. With a free lane the CAV can still swerve once
a lane change shows, and hedging there cost road-edge crashes (README, "Hedging").
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.features import POSITION, STATE_FEATURES

ADJACENT_MIN_M = 2.5  # [m] lateral offset from which a car is in another lane (lanes are 4 m)
ADJACENT_MAX_M = 6.0  # [m] ... up to which it is in the next one
Y, VY, AY = (STATE_FEATURES.index(f) for f in ("y", "vy", "ay"))


def lane_change_profile(delta_y: np.ndarray, steps: int, dt_s: float, duration_s: float) -> tuple[np.ndarray, ...]:
    """Lateral displacement, velocity and acceleration (K, steps) of a cosine lane change by
    `delta_y` (K,) [m] over `duration_s`, after each of `steps` steps of `dt_s`. Velocity and
    acceleration are backward differences over the step, as the observations' are
    (`pipeline.sim.env`), from rest at the start."""
    t = np.minimum(dt_s * np.arange(0, steps + 1), duration_s)  # held once complete
    d = delta_y[:, None] * 0.5 * (1 - np.cos(np.pi * t / duration_s))[None]  # (K, steps + 1), d[:, 0] = 0
    v = np.diff(d, axis=1, prepend=0.0) / dt_s
    a = np.diff(v, axis=1, prepend=0.0) / dt_s
    return d[:, 1:], v[:, 1:], a[:, 1:]


def candidates(current: np.ndarray, range_m: float) -> np.ndarray:
    """Indices (among the HDV rows 1..V-1 of the current states (V, 6), minus one) of the
    drivers in an adjacent lane within `range_m` of the CAV along the road."""
    rel = current[1:, POSITION] - current[0, POSITION]
    lateral = np.abs(rel[:, 1])
    return np.flatnonzero((lateral >= ADJACENT_MIN_M) & (lateral <= ADJACENT_MAX_M) & (np.abs(rel[:, 0]) <= range_m))


def boxed(current: np.ndarray, edges_y: tuple[float, float], range_m: float, lane_width_m: float) -> bool:
    """Whether the CAV (row 0 of the current states (V, 6)) has no free lane beside it: on each
    side the next lane's centre (`lane_width_m` over) lies beyond a road edge, or an HDV in that
    lane (lateral offset `ADJACENT_MIN_M`-`ADJACENT_MAX_M` on that side) is within `range_m` of
    the CAV along the road."""
    rel = current[1:, POSITION] - current[0, POSITION]
    for side in (-1.0, 1.0):
        lane_y = current[0, Y] + side * lane_width_m
        if not edges_y[0] < lane_y < edges_y[1]:
            continue  # no lane on this side
        offset = side * rel[:, 1]
        if not np.any((offset >= ADJACENT_MIN_M) & (offset <= ADJACENT_MAX_M) & (np.abs(rel[:, 0]) <= range_m)):
            return False
    return True


def with_intents(
    states: np.ndarray, current: np.ndarray, probability: float, duration_s: float, range_m: float, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Predicted scenes (1, B, H, V, 6) and the current states (V, 6) -> (1 + K, B, H, V, 6)
    scenes and their weights (1 + K,): the nominal future, then one particle per candidate
    driver (`candidates`) changing lanes towards the CAV. K = 0 returns the input, weight 1."""
    if states.shape[0] != 1:
        raise ValueError(f"intent hypotheses extend one predicted future, got {states.shape[0]} particles")
    movers = candidates(current, range_m)
    if len(movers) == 0:
        return states, np.ones(1)
    delta_y = current[0, Y] - current[1 + movers, Y]
    d, v, a = lane_change_profile(delta_y, states.shape[2], dt_s, duration_s)  # (K, H)
    out = np.repeat(states, 1 + len(movers), axis=0)
    for k, row in enumerate(1 + movers):
        out[1 + k, :, :, row, Y] += d[k]
        out[1 + k, :, :, row, VY] += v[k]
        out[1 + k, :, :, row, AY] += a[k]
    weights = np.concatenate([[1.0 - probability], np.full(len(movers), probability / len(movers))])
    return out, weights
