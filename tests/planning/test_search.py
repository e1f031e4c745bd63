import pytest

from pipeline.sim import KEEP
from pipeline.sim.config import SPEEDS_MPS
from pipeline.sim.env import CrashImminentEnv
from pipeline.sim.families import FAMILIES, MIXED
from pipeline.planning.search import escape_rate, find_escape, replay


@pytest.mark.parametrize("family", list(FAMILIES))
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


@pytest.mark.slow
@pytest.mark.parametrize("family", [*FAMILIES, MIXED])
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
@pytest.mark.parametrize("family", list(FAMILIES))
@pytest.mark.parametrize("speed", SPEEDS_MPS)
def test_escape_found_for_95_percent_of_100_seeds(family, speed):
    rate, failed = escape_rate(family, speed, range(100))
    assert rate >= 0.95, failed
