"""The criticality measures, each on a case computed by hand (to 1e-6), TTC against the TTC cost's
own on the same states, and an evaluation's per-episode values."""

import math

import numpy as np
import pytest

from pipeline.criticality import (
    MEASURES,
    Criticality,
    PhysicsManoeuvres,
    distribution_metrics,
    drac_mps2,
    episode_criticality,
    headway_m,
    occupancy,
    post_encroachment_time_s,
    time_headway_s,
    time_to_manoeuvre_s,
    ttc_s,
)
from pipeline.planning.cost import TTCCost

DT = 0.05


def point_mass_brake(decel_mps2: float):
    """CriMe's manoeuvre model: a point mass braking at a constant deceleration to a stop."""

    def profile(speed, steps, actuators=None):
        tau = DT * np.arange(1, steps + 1)
        stop = speed / decel_mps2
        t = np.minimum(tau, stop)
        forward = speed * t - decel_mps2 * t * t / 2
        return np.stack([forward, np.zeros(steps), np.zeros(steps)], axis=1)

    return profile


def parked_at(x_m: float, steps: int = 100):
    """A car standing still at x (centre), y 0, for `steps` steps: (positions, velocities)."""
    pos = np.tile([[x_m, 0.0]], (steps, 1))[:, None, :]
    return pos, np.zeros_like(pos)


def test_headway_is_front_to_rear_and_inf_behind():
    assert headway_m(0.0, 30.0) == 25.0
    assert headway_m(0.0, -30.0) == math.inf


def test_time_headway_by_hand():
    """CAV front at 2.5 m, 20 m/s; the other's rear at 30 m: the front passes 30 m after
    27.5 / 20 = 1.375 s, i.e. at the 28th step: THW = 28 x 0.05 = 1.4 s (CriMe counts steps)."""
    front = 2.5 + 20 * DT * np.arange(1, 200)
    assert time_headway_s(front, 30.0, 2.5, DT) == pytest.approx(1.4, abs=1e-6)
    assert time_headway_s(front, 2.0, 2.5, DT) == math.inf  # already past its rear
    assert time_headway_s(front[:10], 30.0, 2.5, DT) == math.inf  # not reached within the episode


def test_ttc_by_hand_constant_velocity_and_constant_acceleration():
    assert ttc_s(20.0, 20.0, 10.0) == pytest.approx(2.0, abs=1e-6)  # 20 m / 10 m/s
    assert ttc_s(20.0, 20.0, 10.0, 0.0, 0.05) == pytest.approx(2.0, abs=1e-6)  # |da| <= 0.1: constant velocity
    # the lead brakes at 4 m/s^2: 20 - 10 t - 2 t^2 = 0, t = (-10 + sqrt(260)) / 4 = 1.5311289 s
    assert ttc_s(20.0, 20.0, 10.0, 0.0, -4.0) == pytest.approx((-10 + math.sqrt(260)) / 4, abs=1e-6)
    assert ttc_s(20.0, 10.0, 20.0) == math.inf  # receding
    assert ttc_s(20.0, 20.0, 10.0, 0.0, 4.0) == math.inf  # 100 - 160 < 0: the lead pulls away in time


def test_ttc_equals_the_ttc_costs_own_on_the_same_states():
    """Same lane, constant velocity: CriMe's HW / closing speed is eq. 4 with one circle per car
    and the cars' length as the safety distance (`TTCCost.vehicle_ttc`)."""
    cost = TTCCost(t_safe_s=math.inf, d_s_m=5.0, lam=0.0, edge_margin_m=1.0, circles=1)
    rng = np.random.default_rng(0)
    for _ in range(200):
        ego_x, gap = rng.uniform(-50, 50), rng.uniform(0.1, 80)
        v_ego, v_other = rng.uniform(5, 40), rng.uniform(0, 40)
        other_x = ego_x + 5.0 + gap
        ours = ttc_s(headway_m(ego_x, other_x), v_ego, v_other)
        theirs = float(cost.vehicle_ttc(np.array([ego_x, 4.0]), np.array([v_ego, 0.0]), np.array([[other_x, 4.0]]), np.array([[v_other, 0.0]]))[0])
        assert ours == pytest.approx(theirs, rel=1e-9, abs=1e-9) if math.isfinite(ours) else theirs == math.inf


def test_drac_by_hand():
    assert drac_mps2(20.0, 20.0, 10.0) == pytest.approx(100 / 40, abs=1e-6)  # dv^2 / (2 HW)
    assert drac_mps2(20.0, 20.0, 10.0, a_other=-2.0) == pytest.approx(2.5 + 2.0, abs=1e-6)  # plus the lead's braking
    assert drac_mps2(20.0, 10.0, 20.0) == 0.0  # receding


def test_time_to_brake_by_hand():
    """20 m/s, a parked car whose rear is 50.5 m ahead of the CAV's front, braking at 8 m/s^2
    (25 m to stop): cruising d steps (1 m each) then braking ends 25 + d m on, clear for d <= 25:
    TTB = 25 x 0.05 = 1.25 s. At 50.5 - 25 - 1 m nothing is left: even braking at once collides."""
    pos, vel = parked_at(2.5 + 50.5 + 2.5)
    assert time_to_manoeuvre_s(np.zeros(2), np.array([20.0, 0.0]), pos, vel, [point_mass_brake(8.0)], DT) == pytest.approx(1.25, abs=1e-6)
    pos, vel = parked_at(2.5 + 24.0 + 2.5)
    assert time_to_manoeuvre_s(np.zeros(2), np.array([20.0, 0.0]), pos, vel, [point_mass_brake(8.0)], DT) == -math.inf
    pos, vel = parked_at(2.5 + 50.5 + 2.5)
    pos[:, :, 1] = 4.0  # in the next lane: no collision predicted
    assert time_to_manoeuvre_s(np.zeros(2), np.array([20.0, 0.0]), pos, vel, [point_mass_brake(8.0)], DT) == math.inf


def test_time_to_steer_by_hand():
    """A swerve that puts the CAV 3 m to the side one step after it starts, then straight on; a
    parked car's rear 10.5 m ahead of its front. A collision is an overlap now or within the next
    step (the simulator's rule): still cruising after 10 steps the front is 0.5 m from the car
    and 1 m from it a step later, a collision; after 9 it swerves in time: TTS = 9 x 0.05 = 0.45 s.
    The later of two manoeuvres counts (the other never avoids it)."""

    def swerve(speed, steps, actuators=None):
        tau = DT * np.arange(1, steps + 1)
        return np.stack([speed * tau, np.full(steps, 3.0), np.zeros(steps)], axis=1)

    pos, vel = parked_at(2.5 + 10.5 + 2.5)
    tts = time_to_manoeuvre_s(np.zeros(2), np.array([20.0, 0.0]), pos, vel, [point_mass_brake(0.01), swerve], DT)
    assert tts == pytest.approx(0.45, abs=1e-6)


def test_post_encroachment_time_by_hand():
    """Two cars at 10 m/s one behind the other, 5 m bumper to bumper, the road cut into 0.5 m
    squares (one per step at this speed): each square the lead leaves is reached by the
    follower's front 5 m / 10 m/s = 0.5 s later: PET 0.5 s; cars that touch: 0."""
    t = np.arange(60)
    lead = np.stack([2.5 + 0.5 * t, np.zeros(60)], axis=1)
    follower = np.stack([-7.5 + 0.5 * t, np.zeros(60)], axis=1)
    flat = np.zeros(60)
    assert post_encroachment_time_s(occupancy(follower, flat), occupancy(lead, flat), DT) == pytest.approx(0.5, abs=1e-6)
    touching = np.stack([-2.0 + 0.5 * t, np.zeros(60)], axis=1)
    assert post_encroachment_time_s(occupancy(touching, flat), occupancy(lead, flat), DT) == 0.0
    apart = lead + np.array([0.0, 10.0])
    assert post_encroachment_time_s(occupancy(follower, flat), occupancy(apart, flat), DT) == math.inf


def test_physics_braking_is_the_cars_own_and_later_starts_never_help():
    """The project's car from 20 m/s with the full brake command: a 0.3 s ramp to 8 m/s^2 (less
    what spins the wheels down), 26-27 m to stop; TTB falls as the parked car comes nearer."""
    from pipeline.sim.config import ScenarioConfig

    m = PhysicsManoeuvres(ScenarioConfig().vehicle_params(), DT, 100)
    stop = m.brake(20.0, 100)[-1, 0]
    assert 20.0**2 / (2 * 8.0) < stop < 20.0**2 / (2 * 8.0) + 20.0 * 0.3
    values = []
    for gap in (60.0, 50.0, 40.0, 20.0):
        pos, vel = parked_at(2.5 + gap + 2.5)
        values.append(time_to_manoeuvre_s(np.zeros(2), np.array([20.0, 0.0]), pos, vel, [m.brake], DT))
    assert values == sorted(values, reverse=True) and values[0] > 0 and values[-1] == -math.inf
    left, right = m.swerve_left(20.0, 30), m.swerve_right(20.0, 30)
    np.testing.assert_allclose(left[:, 1], -right[:, 1])
    assert right[-1, 1] > 1.0  # a full-lock swerve moves the car a metre and more to the side in 1.5 s


def test_an_episodes_measures_from_a_keep_keep_crash_and_a_far_car():
    """Driving on into a parked car: every measure shrinks towards the impact, TTB and TTS end
    past the point of no return; a car far away in another lane leaves them all at inf (DRAC 0)."""
    from pipeline.sim.config import ScenarioConfig

    steps = 60
    t = np.arange(steps)[:, None]
    ego = np.concatenate([np.hstack([20.0 * DT * t, np.zeros_like(t)]), np.hstack([np.full_like(t, 50.0), np.zeros_like(t)])], axis=1)
    pos = ego.reshape(steps, 2, 2).astype(float)
    vel = np.zeros_like(pos)
    vel[:, 0, 0] = 20.0
    heading = np.zeros((steps, 2))
    m = PhysicsManoeuvres(ScenarioConfig().vehicle_params(), DT, 100)
    out = episode_criticality(pos, vel, np.zeros_like(pos), heading, DT, 4.0, m.brake, [m.swerve_left, m.swerve_right])
    assert list(out) == list(MEASURES)
    assert out["ttb_min_s"] == -math.inf and out["tts_min_s"] == -math.inf
    assert out["ttc_min_s"] == 0.0  # at step 45 the CAV's front is at the car's rear (47.5 m)
    assert out["thw_min_s"] == pytest.approx(DT)
    assert out["drac_max_mps2"] > 20.0 and math.isfinite(out["pet_min_s"])
    pos[:, 1, 1] = 8.0  # two lanes over
    out = episode_criticality(pos, vel, np.zeros_like(pos), heading, DT, 4.0, m.brake, [m.swerve_left, m.swerve_right])
    assert out == {"thw_min_s": math.inf, "ttc_min_s": math.inf, "ttb_min_s": math.inf, "tts_min_s": math.inf,
                   "pet_min_s": math.inf, "drac_max_mps2": 0.0}  # fmt: skip


def test_a_run_logs_each_measures_distribution_and_counts():
    rows = [dict(zip(MEASURES, v)) for v in ([1.0, 2.0, 0.5, 0.2, 0.3, 3.0], [2.0, math.inf, -math.inf, 0.4, math.inf, 0.0])]
    out = distribution_metrics(rows)
    assert out["crit_thw_min_s_p50"] == 1.5 and out["crit_ttc_min_s_finite"] == 1 and out["crit_ttb_min_s_past"] == 1
    assert "crit_pet_min_s_p50" in out and all(math.isfinite(v) for v in out.values())


def test_the_tracker_summarises_each_episode_of_an_env():
    from pipeline.sim.env import CrashImminentEnv

    env = CrashImminentEnv(config={"family": "ncap_ccrb", "ncap_ccrb": {"cell": "v50kph_gap12m_a6mps2"}})
    tracker = Criticality()
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        while True:
            obs, _, terminated, truncated, _ = env.step(4)
            tracker.on_step(env, obs, 4)
            if terminated or truncated:
                break
    assert len(tracker.per_episode) == 2 and tracker.per_episode[0] == tracker.per_episode[1]
    assert tracker.per_episode[0]["ttb_min_s"] == -math.inf  # keep/keep into a car braking at 6 m/s^2, 12 m ahead


def test_the_collision_test_skips_only_pairs_too_far_apart_to_meet():
    """`_hits` tests the footprints of only the pairs near enough to meet within a step: on
    random scenes (many close calls) it flags exactly the steps the full test over every pair does."""
    from pipeline.criticality import LENGTH_M, WIDTH_M, _hits, _units
    from pipeline.planning.collision import rectangles_overlap

    rng = np.random.default_rng(0)
    flagged = 0
    for _ in range(200):
        ego_pos, ego_vel = rng.uniform(-3, 3, (40, 2)), rng.normal([20.0, 0.0], [5.0, 2.0], (40, 2))
        others_pos, others_vel = rng.uniform(-12, 12, (40, 4, 2)), rng.normal([15.0, 0.0], [8.0, 3.0], (40, 4, 2))
        overlap = rectangles_overlap(ego_pos[:, None], ego_vel[:, None], others_pos, others_vel, LENGTH_M, WIDTH_M, DT)
        heading = _units(np.arctan2(ego_vel[:, 1], ego_vel[:, 0]))
        ahead = np.einsum("kmi,ki->km", others_pos - ego_pos[:, None], heading) >= -LENGTH_M / 2
        every_pair = (overlap & ahead).any(axis=1)
        assert np.array_equal(_hits(ego_pos, ego_vel, others_pos, others_vel, DT, LENGTH_M, WIDTH_M), every_pair)
        flagged += int(every_pair.sum())
    assert 0 < flagged < 200 * 40  # both outcomes occur
