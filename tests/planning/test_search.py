import pytest

from pipeline.sim import KEEP
from pipeline.sim.config import SPEEDS_MPS
from pipeline.sim.env import CrashImminentEnv
from pipeline.sim.families import FAMILIES, MIXED, stochastic_families
from pipeline.planning.search import escape_rate, find_escape, replay


@pytest.mark.parametrize("family", list(stochastic_families()))
def test_search_finds_an_escape_that_replays(family):
    # the family's nominal episode (every range at its midpoint): whether the drawn episodes are
    # solvable is the slow test's statistic (>= 95 of 100 seeds), not a one-seed check
    nominal = FAMILIES[family].params().nominal()
    env = CrashImminentEnv(config={"family": family, "speed": 20, family: nominal})
    env.reset(seed=4)
    found = find_escape(env)
    assert found.actions is not None
    assert env.steps == 0  # the search works on copies
    env.reset(seed=4)
    assert replay(env, found.actions)["success"]


def test_copies_are_deterministic():
    import copy

    env = CrashImminentEnv(config={"family": "mixed"})
    env.reset(seed=9)
    a, b = copy.deepcopy(env), copy.deepcopy(env)
    for act in [5, 5, 4, 1, 7] * 4:
        oa, *_ = a.step(act)
        ob, *_ = b.step(act)
    assert (oa == ob).all()


def test_a_copy_is_the_episode_and_leaves_it_alone():
    # copies share the read-only lanes and spaces (the cheap copy), nothing that a step changes
    import copy

    import numpy as np

    env = CrashImminentEnv(config={"family": "mixed", "traffic_vehicles": 6, "sensor_noise_pos_m": 0.2})
    env.reset(seed=3)
    for act in (5, 2, 4):
        env.step(act)
    before = env.state_matrix().copy()
    twin = copy.deepcopy(env)
    assert twin.road.network is env.road.network and twin.action_space is env.action_space
    assert twin.road is not env.road and twin.np_random is not env.np_random
    for mine, its in zip(env.road.vehicles, twin.road.vehicles):
        assert its is not mine and its.dynamics is not mine.dynamics
        assert its.road is twin.road and its.lane is mine.lane  # the copy's vehicles drive on the shared lanes
    outs = [twin.step(act) for act in [7, 7, 1, 4, 3] * 5]
    np.testing.assert_array_equal(env.state_matrix(), before)  # stepping the copy left the episode alone
    for act, (obs, reward, terminated, truncated, info) in zip([7, 7, 1, 4, 3] * 5, outs):
        mine = env.step(act)
        np.testing.assert_array_equal(mine[0], obs)  # noise draws included: the sensor RNG is copied
        assert mine[1:4] == (reward, terminated, truncated) and mine[4]["vehicle_ids"] == info["vehicle_ids"]


@pytest.mark.slow
@pytest.mark.parametrize("family", [*stochastic_families(), MIXED])
@pytest.mark.parametrize("speed", SPEEDS_MPS)
def test_keep_policy_crashes_on_100_seeds(family, speed):
    env = CrashImminentEnv(config={"family": family, "speed": speed})
    for seed in range(100):
        env.reset(seed=seed)
        while True:
            _, _, terminated, truncated, info = env.step(KEEP)
            if terminated or truncated:
                break
        assert info["crashed"], (family, speed, seed)


@pytest.mark.slow
@pytest.mark.parametrize("family", list(stochastic_families()))
@pytest.mark.parametrize("speed", SPEEDS_MPS)
def test_escape_found_for_95_percent_of_100_seeds(family, speed):
    rate, failed = escape_rate(family, speed, range(100))
    assert rate >= 0.95, failed


def test_find_escape_tries_each_segment_length_in_order_and_stops_at_the_first_escape(monkeypatch):
    from pipeline.planning import search

    calls = []

    def fake_beam_search(env, *, beam_width, segment_steps):
        calls.append((segment_steps, beam_width))
        found = (segment_steps, beam_width) == (4, 16)
        return search.Escape([KEEP] if found else None, sim_steps=10)

    monkeypatch.setattr(search, "beam_search", fake_beam_search)
    found = search.find_escape(None, beam_widths=(6, 16, 40), segment_steps=(5, 4, 3))
    assert calls == [(5, 6), (5, 16), (5, 40), (4, 6), (4, 16)]
    assert found.actions == [KEEP] and found.sim_steps == 50
    calls.clear()
    assert search.find_escape(None, beam_widths=(6,), segment_steps=5).actions is None
    assert calls == [(5, 6)]
    assert search.SEGMENT_STEPS[0] == 5  # 5-step segments first: the escapes found before stay the same


def nominal_env(family, speed=20, **fixed):
    nominal = {**FAMILIES[family].params().nominal(), **fixed}
    env = CrashImminentEnv(config={"family": family, "speed": speed, family: nominal})
    env.reset(seed=4)
    return env


@pytest.mark.parametrize(
    "family, start_key, start_s",
    [("side_left", "lane_change_start_s", 0.5), ("double", "lane_change_start_s", 0.8), ("lead_brake", "brake_start_s", 0.6)],
)
def test_the_error_becomes_visible_shortly_after_it_starts(family, start_key, start_s):
    from pipeline.planning.search import keep_until_error

    env = nominal_env(family, **{start_key: start_s})
    actions = keep_until_error(env, 0.0)
    start = int(round(start_s * 20))
    assert actions == [KEEP] * len(actions)
    assert start <= len(actions) <= start + 5  # lateral speed or deceleration past its threshold within 0.25 s
    later = nominal_env(family, **{start_key: start_s})
    assert len(keep_until_error(later, 0.3)) == len(actions) + 6  # plus the reaction delay, whole steps


def test_a_driver_braking_in_traffic_is_not_the_error():
    """With background traffic the HDV alongside (`lead`) brakes past the onset threshold in the
    first steps; the reacting driver's search must still wait for the at-fault driver's lane change."""
    from pipeline.planning.search import AX, ONSET_DECEL_MPS2, keep_until_error
    from pipeline.sim.features import STATE

    config = {"family": "double", "speed": 25, "traffic_vehicles": 8, "double": {"lane_change_start_s": 0.8}}
    env, start = CrashImminentEnv(config=config), int(round(0.8 * 20))
    lead_braked_before = 0
    for seed in range(4):
        env.reset(seed=seed)
        lead = env.vehicle_roles.index("lead")
        for _ in range(start):
            lead_braked_before += env.state_matrix()[lead, STATE][AX] < -ONSET_DECEL_MPS2
            env.step(KEEP)
        env.reset(seed=seed)
        assert start <= len(keep_until_error(env, 0.0)) <= start + 5
    assert lead_braked_before  # the case this guards: a lead braking before the lane change


def test_a_reactive_search_starts_after_the_error_and_its_escape_replays():
    from pipeline.planning.search import escapes, keep_until_error

    env = nominal_env("side_left")
    assert escapes(env, 4, reactive_delay_s=0.0)  # the nominal episode: reacting at once suffices
    env = nominal_env("side_left")
    assert keep_until_error(env, 3.0) is None  # keep/keep for 3 s more: the CAV is hit first
    assert not escapes(nominal_env("side_left"), 4, reactive_delay_s=3.0)
