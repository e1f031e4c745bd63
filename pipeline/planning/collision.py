"""Collisions in predicted scenes, with the simulator's own geometry, vectorised.

A learned rollout never crashes by itself: its states go on through another car or off the
road, and the TTC cost (`pipeline.planning.cost`) scores a predicted overlap like any pair
inside the safety distance (1 / `ttc_floor_s` per step), no worse than a follower closing in
behind. `predicted_crashes` marks the steps at and after the first predicted collision, so
that the MPC agent can score them as the true simulator's rollouts are scored (`crash_cost`
per step, `pipeline.planning.agents.MPCAgent`, key `planner.crash_check`).

A collision is what ends an episode (`pipeline.sim.env.CrashImminentEnv.collision`), and the
simulator calls it one when it will happen within the next step at constant velocity
(highway-env's `are_polygons_intersecting` with each vehicle's displacement over `dt`):
- two footprints overlap within `dt_s`: each vehicle a `length_m` x `width_m` rectangle
  centred on its position, its long axis along its velocity (the states carry no heading),
  separating axes with the pair's relative displacement swept along each axis, as highway-env
  sweeps it;
- the CAV's footprint reaches a road edge line now or after `dt_s` (`RoadEdge.touches`: its
  extent along y, at or past the line).
Taking the velocity for the heading misses some of the simulator's crashes of a car sliding
near its tyres' limit and flags none it does not have: measured on random-action episodes in
`tests/planning/test_collision.py`.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.features import ACCELERATION, POSITION, VELOCITY


def headings(vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (cos, sin) along velocities (..., 2); +x for a vehicle at rest."""
    speed = np.hypot(vel[..., 0], vel[..., 1])
    moving = speed > 1e-6
    safe = np.where(moving, speed, 1.0)
    return np.where(moving, vel[..., 0] / safe, 1.0), np.where(moving, vel[..., 1] / safe, 0.0)


def rectangles_overlap(pos_a, vel_a, pos_b, vel_b, length_m: float, width_m: float, dt_s: float = 0.0) -> np.ndarray:
    """(...) bool: the footprints of vehicles a and b (positions, velocities (..., 2),
    broadcast against each other) overlap or touch now or, at constant velocity, within the
    next `dt_s`. Separating-axis test over the four edge normals of the two rectangles; along
    each axis the centre distance sweeps from now to `dt_s` on."""
    ca, sa = headings(vel_a)
    cb, sb = headings(vel_b)
    dx = pos_b[..., 0] - pos_a[..., 0]
    dy = pos_b[..., 1] - pos_a[..., 1]
    mx = (vel_b[..., 0] - vel_a[..., 0]) * dt_s  # b's displacement relative to a over dt_s
    my = (vel_b[..., 1] - vel_a[..., 1]) * dt_s
    hl, hw = length_m / 2, width_m / 2
    separated = np.zeros(np.broadcast_shapes(dx.shape, mx.shape, ca.shape, cb.shape), dtype=bool)
    for ux, uy in ((ca, sa), (-sa, ca), (cb, sb), (-sb, cb)):  # a's long and short axes, then b's
        start = dx * ux + dy * uy
        end = start + mx * ux + my * uy
        crosses = np.sign(start) != np.sign(end)
        closest = np.where(crosses, 0.0, np.minimum(np.abs(start), np.abs(end)))
        reach_a = hl * np.abs(ca * ux + sa * uy) + hw * np.abs(-sa * ux + ca * uy)
        reach_b = hl * np.abs(cb * ux + sb * uy) + hw * np.abs(-sb * ux + cb * uy)
        separated |= closest > reach_a + reach_b
    return ~separated


def beyond_edges(pos, vel, edges_y: tuple[float, float], length_m: float, width_m: float, dt_s: float = 0.0) -> np.ndarray:
    """(...) bool: the footprint (positions, velocities (..., 2)) reaches past the low-y or
    the high-y edge line now or `dt_s` on, as `pipeline.sim.vehicles.RoadEdge.touches` decides."""
    c, s = headings(vel)
    half_y = 0.5 * (length_m * np.abs(s) + width_m * np.abs(c))
    low, high = edges_y
    y_min = np.minimum(pos[..., 1], pos[..., 1] + vel[..., 1] * dt_s)
    y_max = np.maximum(pos[..., 1], pos[..., 1] + vel[..., 1] * dt_s)
    return (y_min - half_y <= low) | (y_max + half_y >= high)


def predicted_crashes(states: np.ndarray, edges_y: tuple[float, float], length_m: float, width_m: float, dt_s: float) -> np.ndarray:
    """Predicted scenes (..., H, V, 6) in STATE_FEATURES order, the CAV in vehicle row 0 ->
    (..., H) bool: True at and after the first step where the CAV overlaps an HDV or
    reaches a road edge (within `dt_s`, the simulator's step, as the simulator decides)."""
    vel = states[..., VELOCITY] + dt_s * states[..., ACCELERATION]  # the next step's, from the last one's
    pos = states[..., POSITION]
    hit = beyond_edges(pos[..., 0, :], vel[..., 0, :], edges_y, length_m, width_m, dt_s)
    if states.shape[-2] > 1:
        pairs = (pos[..., :1, :], vel[..., :1, :], pos[..., 1:, :], vel[..., 1:, :])  # the CAV against each HDV
        near = may_overlap(pairs[2] - pairs[0], (pairs[3] - pairs[1]) * dt_s, length_m, width_m)
        overlap = np.zeros(near.shape, dtype=bool)
        if near.any():  # the test on the near pairs only, gathered flat: the others are separated
            overlap[near] = rectangles_overlap(*(np.broadcast_to(a, (*near.shape, 2))[near] for a in pairs), length_m, width_m, dt_s)
        hit = hit | overlap.any(axis=-1)
    return np.logical_or.accumulate(hit, axis=-1)


def may_overlap(offset: np.ndarray, sweep: np.ndarray, length_m: float, width_m: float) -> np.ndarray:
    """(...) bool: False where `rectangles_overlap` provably finds the pair separated, from the
    centre offset (..., 2) and the relative displacement over the step (..., 2). Along one of a's
    two axes the offset's projection is at least |offset| / sqrt(2); each footprint reaches at
    most its half diagonal r along any axis; so |offset| > sqrt(2) (2 r + |sweep|) separates the
    pair along that axis over the whole sweep (a 1e-6 m margin covers rounding). With
    background traffic most pairs are that far."""
    r = float(np.hypot(length_m / 2, width_m / 2))
    bound = np.sqrt(2.0) * (2 * r + np.abs(sweep[..., 0]) + np.abs(sweep[..., 1])) + 1e-6  # |sweep| <= |sx| + |sy|
    return offset[..., 0] * offset[..., 0] + offset[..., 1] * offset[..., 1] <= bound * bound
