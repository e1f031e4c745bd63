"""Collisions in predicted scenes (`pipeline.planning.collision`): the geometry against hand
cases, and against the simulator's own crashes on random-action episodes."""

import numpy as np
import pytest

from pipeline.planning.collision import beyond_edges, may_overlap, predicted_crashes, rectangles_overlap
from pipeline.sim.env import DT_S, CrashImminentEnv
from pipeline.sim.features import STATE

L, W = 5.0, 2.0
EAST = np.array([20.0, 0.0])
NORTH = np.array([0.0, 20.0])
EDGES = (-2.0, 10.0)


def overlap(pos_b, vel_b=EAST, vel_a=EAST, dt=0.0):
    return bool(rectangles_overlap(np.zeros(2), vel_a, np.asarray(pos_b, float), vel_b, L, W, dt))


@pytest.mark.parametrize(
    "pos_b, vel_b, expected",
    [
        ([0.0, 2.0], EAST, True),  # alongside, sides touching
        ([0.0, 2.05], EAST, False),
        ([5.0, 0.0], EAST, True),  # nose to tail
        ([5.05, 0.0], EAST, False),
        ([4.9, 1.9], EAST, True),  # corners overlapping
        ([4.9, 2.1], EAST, False),
        ([3.5, 0.0], NORTH, True),  # b across a's nose: 2.5 + 1 m
        ([3.6, 0.0], NORTH, False),
        ([0.0, 3.5], NORTH, True),  # b's nose at a's side: 1 + 2.5 m
        ([0.0, 3.6], NORTH, False),
    ],
)
def test_footprints_overlap_exactly_where_the_rectangles_meet(pos_b, vel_b, expected):
    assert overlap(pos_b, vel_b) is expected
    assert overlap(np.negative(pos_b), vel_b) is expected  # symmetric


def test_a_rotated_footprint_reaches_further_than_an_aligned_one():
    diagonal = np.array([20.0, 20.0])  # 45 degrees: the corner sticks out 2.47 m from the centre along x
    assert overlap([4.8, 0.0], vel_b=diagonal)
    assert not overlap([5.0, 0.0], vel_b=diagonal)  # 2.5 + (2.5 + 1) / sqrt(2) = 4.97 m


def test_the_sweep_catches_what_meets_within_the_step():
    closing = np.array([-20.0, 0.0])  # b, 6 m ahead, closes 40 m/s on a: 2 m over 0.05 s
    assert not overlap([6.0, 0.0], vel_b=closing)
    assert overlap([6.0, 0.0], vel_b=closing, dt=0.05)
    assert not overlap([8.0, 0.0], vel_b=closing, dt=0.05)
    passing = np.array([400.0, 0.0])  # b passes right through a within the step
    assert overlap([-10.0, 0.0], vel_b=passing, dt=0.05)


def test_road_edges_with_the_footprints_extent():
    assert beyond_edges(np.array([0.0, -1.0]), EAST, EDGES, L, W)  # the side on the low edge
    assert not beyond_edges(np.array([0.0, -0.95]), EAST, EDGES, L, W)
    assert beyond_edges(np.array([0.0, 9.0]), EAST, EDGES, L, W)
    sideways = np.array([10.0, 10.0])  # a heading of 45 degrees: half extent 2.47 m along y
    assert beyond_edges(np.array([0.0, 7.6]), sideways, EDGES, L, W)
    assert not beyond_edges(np.array([0.0, 7.6]), EAST, EDGES, L, W)
    drifting = np.array([20.0, -0.4])  # 0.02 m towards the low edge within 0.05 s (half extent 1.05 m)
    assert not beyond_edges(np.array([0.0, -0.94]), drifting, EDGES, L, W)
    assert beyond_edges(np.array([0.0, -0.94]), drifting, EDGES, L, W, dt_s=0.05)


def scene(cav_xy, hdv_xy, v=20.0):
    """One predicted scene (V, 6): every vehicle moving along +x at v, no acceleration."""
    rows = [[*cav_xy, v, 0, 0, 0]] + [[*xy, v, 0, 0, 0] for xy in hdv_xy]
    return np.array(rows, dtype=float)


def test_predicted_crashes_latch_from_the_first_collision_on():
    steps = np.stack(
        [
            scene([0, 4], [[10, 4]]),
            scene([6, 4], [[10, 4]]),  # 4 m apart centre to centre: footprints overlap
            scene([12, 4], [[10, 4]]),  # through it: apart again, but the crash happened
            scene([12, -1.5], [[30, 4]]),  # and off the road too
        ]
    )
    batch = np.stack([steps, np.stack([scene([0, 4], [[10, 4]])] * 4)])  # (B=2, H=4, V=2, 6)
    crashed = predicted_crashes(batch, EDGES, L, W, 0.0)
    assert crashed.tolist() == [[False, True, True, True], [False, False, False, False]]
    assert predicted_crashes(batch[:, :, :1], EDGES, L, W, 0.0).tolist() == [[False, False, False, True], [False] * 4]


def test_the_distance_prefilter_leaves_out_only_pairs_the_full_test_separates():
    """`may_overlap` is False only where `rectangles_overlap` finds the pair apart: on random
    pairs at every heading and relative speed up to 60 m/s (the sweep), including touching ones;
    and `predicted_crashes` with it equals the test of every pair, on scenes with near and far
    HDVs (background traffic)."""
    rng = np.random.default_rng(5)
    n = 200_000
    pos_b = rng.uniform(-14, 14, size=(n, 2))
    vel_a, vel_b = (rng.uniform(1, 30, size=(n, 1)) * unit(rng.uniform(-np.pi, np.pi, size=n)) for _ in range(2))
    for dt in (0.0, DT_S, 0.1):
        apart = ~may_overlap(pos_b, (vel_b - vel_a) * dt, L, W)
        assert apart.mean() > 0.3  # it does leave pairs out
        assert not rectangles_overlap(np.zeros((n, 2)), vel_a, pos_b, vel_b, L, W, dt)[apart].any()
    states = np.zeros((39, 20, 12, 6))
    states[..., 0, 0:2] = rng.normal([0, 4], [2, 1], size=(39, 20, 2))
    states[..., 1:, 0:2] = rng.normal([0, 4], [12, 4], size=(39, 20, 11, 2))
    states[..., 2:4] = rng.normal([25, 0], [3, 1], size=(39, 20, 12, 2))
    states[..., 4:6] = rng.normal(0, 3, size=(39, 20, 12, 2))
    vel = states[..., 2:4] + DT_S * states[..., 4:6]
    every = rectangles_overlap(states[..., :1, 0:2], vel[..., :1, :], states[..., 1:, 0:2], vel[..., 1:, :], L, W, DT_S).any(-1)
    every = np.logical_or.accumulate(every | beyond_edges(states[..., 0, 0:2], vel[..., 0, :], (-50.0, 50.0), L, W, DT_S), axis=-1)
    assert 0 < every.mean() < 1
    np.testing.assert_array_equal(predicted_crashes(states, (-50.0, 50.0), L, W, DT_S), every)


def unit(angle):
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def test_the_check_agrees_with_the_simulators_crashes():
    """On the true states of random-action episodes (the `observation` convention: velocities
    and accelerations are finite differences over the last step), the check never flags a
    scene more than one step before the simulator ends the episode with a crash, and it flags
    nearly every crash at its step. Measured over 90 such episodes: 85 of 90 crashes flagged,
    every early flag one step before a crash; the misses are a car sliding 7-18 degrees off
    its velocity (the states carry no heading)."""
    rng = np.random.default_rng(0)
    env = CrashImminentEnv(config={"family": "mixed"})
    crashes = caught = 0
    for seed in range(30):
        env.reset(seed=seed, options={"config": {"speed": (15.0, 20.0, 25.0)[seed % 3]}})
        flagged_at = None
        while True:
            _, _, terminated, truncated, info = env.step(int(rng.integers(9)))
            flagged = bool(predicted_crashes(env.state_matrix()[None, :, STATE], env.road_edges_y, L, W, DT_S)[0])
            if flagged and flagged_at is None:
                flagged_at = env.steps
            if terminated or truncated:
                break
        if info["collision"] is None:
            assert flagged_at is None, f"seed {seed}: flagged at step {flagged_at}, no crash"
        else:
            crashes += 1
            caught += flagged_at is not None
            assert flagged_at is None or flagged_at >= env.steps - 1, f"seed {seed}: flagged {env.steps - flagged_at} steps early"
    assert crashes >= 20
    assert caught >= 0.9 * crashes, f"{caught} of {crashes} crashes flagged"
