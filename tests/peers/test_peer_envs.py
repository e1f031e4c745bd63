"""Training envs: every episode on its own known seed, none an evaluation or warm-up seed; the
sparse reward is the env's; the shaped one adds the planner's TTC cost, capped."""

import itertools

import numpy as np
import pytest

from pipeline.collect import SEEDS_PER_BASE, WARMUP_SEED_OFFSET, episode_seeds
from pipeline.errors import ConfigError
from pipeline.peers.envs import MAX_TRAINING_EPISODES, PeerReward, SeededEpisodes, make_env, training_seeds
from pipeline.peers.view import FixedView
from pipeline.planning.cost import TTCCost
from pipeline.planning.objective import Objective
from pipeline.planning.terms import Crash, EdgeTTC, VehicleTTC
from pipeline.sim.config import ScenarioConfig
from pipeline.sim.env import CrashImminentEnv

SCENARIO = ScenarioConfig.from_dict({"family": "mixed", "speed": 25})
COST = Objective({"ttc": VehicleTTC(weight=1.0), "road_edges": EdgeTTC(weight=1.0), "crash": Crash(weight=1e6)},
                 discount=0.99, tail_steps=0, risk="mean", risk_alpha=0.1)  # conf/planner/cost/ttc.yaml
REFERENCE = TTCCost(t_safe_s=5.0, d_s_m=0.5, lam=1.0, edge_margin_m=1.5, circles=3)  # eq. 4 + eq. 5 of the same scene


def test_training_seeds_are_disjoint_between_envs_and_from_every_evaluation_and_warmup_seed():
    evaluation = {int(s) for base in range(10) for s in episode_seeds(base, 10_000)}  # plan_eval seed=0..9
    warmup = {int(s) for base in range(10) for s in episode_seeds(base, 10_000, WARMUP_SEED_OFFSET)}
    for seed in range(3):
        drawn = [s for k in range(4) for s in itertools.islice(training_seeds(seed, k, 4), 2000)]
        assert len(set(drawn)) == len(drawn)  # no two envs share a seed
        assert not set(drawn) & evaluation and not set(drawn) & warmup
        assert min(d % SEEDS_PER_BASE for d in drawn) >= 2 * WARMUP_SEED_OFFSET  # above any evaluation or warm-up count used
    last = episode_seeds(0, 1, 5_000_000)[0] + MAX_TRAINING_EPISODES - 1
    assert last < SEEDS_PER_BASE  # the block ends before seed=1's evaluation seeds


def test_a_reset_takes_the_next_training_seed_whatever_seed_is_passed():
    env = SeededEpisodes(CrashImminentEnv(SCENARIO.to_dict()), training_seeds(2, 1, 4))
    a, _ = env.reset(seed=0)
    b, _ = env.reset(seed=0)
    expected = list(itertools.islice(training_seeds(2, 1, 4), 2))
    assert env.episode_seeds == expected
    ref = CrashImminentEnv(SCENARIO.to_dict())
    assert np.array_equal(a, ref.reset(seed=expected[0])[0]) and np.array_equal(b, ref.reset(seed=expected[1])[0])


def run(env, actions):
    env.reset()
    rewards, infos, obs_seen = [], [], []
    for action in actions:
        obs, r, terminated, truncated, info = env.step(action)
        rewards.append(r)
        infos.append(info)
        obs_seen.append(obs)
        if terminated or truncated:
            break
    return rewards, infos, obs_seen


def test_the_sparse_reward_is_the_envs_own_and_the_shaped_one_adds_the_capped_ttc_cost():
    keep = [4] * 100  # keep/keep crashes: every episode is crash-imminent
    sparse = PeerReward(SeededEpisodes(CrashImminentEnv(SCENARIO.to_dict()), training_seeds(0, 0, 1)), "sparse")
    shaped = PeerReward(SeededEpisodes(CrashImminentEnv(SCENARIO.to_dict()), training_seeds(0, 0, 1)), "ttc", COST, 0.01, 10.0)
    r_sparse, infos, _ = run(sparse, keep)
    r_shaped, _, obs = run(shaped, keep)
    assert r_sparse == [info["crash_reward"] for info in infos] and r_sparse[-1] == -1.0 and set(r_sparse[:-1]) == {0.0}
    edges = shaped.env.unwrapped.road_edges_y
    expected = [r - 0.01 * min(float(REFERENCE.of_states(o[:, :6], edges)) / 10.0, 1.0) for r, o in zip(r_sparse, obs)]
    assert r_shaped == pytest.approx(expected)
    assert min(r_shaped[:-1]) < 0  # the closing threat is priced before the crash


def test_an_unknown_reward_or_a_shaped_one_without_a_cost_is_refused_naming_the_key():
    env = CrashImminentEnv(SCENARIO.to_dict())
    with pytest.raises(ConfigError, match="peer.reward"):
        PeerReward(env, "dense")
    with pytest.raises(ConfigError, match="peer.cost"):
        PeerReward(env, "ttc")


def test_the_training_env_observes_the_fixed_view():
    env = make_env(SCENARIO, FixedView(4), training_seeds(0, 0, 1), "sparse")
    obs, _ = env.reset()
    assert env.observation_space.shape == (FixedView(4).size,) and env.observation_space.contains(obs)
