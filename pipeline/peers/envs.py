"""The environments a model-free peer trains in: `CrashImminent-v0` behind three wrappers.

- `SeededEpisodes`: every reset takes the next seed of a fixed sequence (`training_seeds`),
  never one an evaluation, the warm-up or another training env uses.
- `PeerReward`: the reward variant. `sparse` is the env's documented reward (-1 on the step
  the CAV crashes, else 0). `ttc` adds, every step, minus `ttc_weight` times the planner's
  objective of the observed scene (`scene_cost`: the TTC terms the MPC planners minimise,
  `planner.cost`) divided by `ttc_cost_cap` and capped at 1: a scene the planner would score
  at or above the cap costs `ttc_weight` per step. `info["crash_reward"]` keeps the env's own.
- `ViewObservation`: the fixed-size view of `pipeline.peers.view`.
"""

from __future__ import annotations

from collections.abc import Iterator

import gymnasium as gym
import numpy as np

from pipeline.collect import SEEDS_PER_BASE, episode_seeds
from pipeline.errors import ConfigError
from pipeline.peers.view import CLIP, FixedView
from pipeline.planning.dynamics import Scene
from pipeline.planning.objective import Predicted
from pipeline.sim.actions import KEEP
from pipeline.sim.env import CrashImminentEnv
from pipeline.sim.features import STATE

TRAINING_SEED_OFFSET = 5_000_000
"""Training episodes of seed s reset with seeds s * SEEDS_PER_BASE + TRAINING_SEED_OFFSET + i:
clear of every evaluation seed (offset 0, below this) and of the warm-up's (1,000,000 + i)."""
MAX_TRAINING_EPISODES = SEEDS_PER_BASE - TRAINING_SEED_OFFSET
REWARDS = ("sparse", "ttc")


def training_seeds(seed: int, env_index: int, n_envs: int) -> Iterator[int]:
    """The reset seeds of training env `env_index` of `n_envs`: every n_envs-th of the run's
    block, so the envs never share one. Raises once the block is used up."""
    block = episode_seeds(seed, 1, TRAINING_SEED_OFFSET)[0]
    for i in range(env_index, MAX_TRAINING_EPISODES, n_envs):
        yield int(block + i)
    raise RuntimeError(f"more than {MAX_TRAINING_EPISODES} training episodes: they would reach the next seed's evaluation seeds")


class SeededEpisodes(gym.Wrapper):
    """Resets with the next seed of `seeds` whatever seed the caller passes (stable-baselines3
    seeds its envs once; this keeps every episode's seed known and disjoint)."""

    def __init__(self, env: gym.Env, seeds: Iterator[int]):
        super().__init__(env)
        self._seeds = seeds
        self.episode_seeds: list[int] = []

    def reset(self, *, seed=None, options=None):
        episode_seed = next(self._seeds)
        self.episode_seeds.append(episode_seed)
        return self.env.reset(seed=episode_seed, options=options)


class PeerReward(gym.Wrapper):
    """The reward variant (module docstring). Observations pass through unchanged."""

    def __init__(self, env: gym.Env, reward: str, cost=None, ttc_weight: float = 0.0, ttc_cost_cap: float = 1.0):
        super().__init__(env)
        if reward not in REWARDS:
            raise ConfigError(f"peer.reward: must be one of {REWARDS}, got {reward!r}")
        if reward == "ttc" and cost is None:
            raise ConfigError("peer.cost: reward=ttc needs the planner's cost node")
        self.reward, self.cost, self.ttc_weight, self.ttc_cost_cap = reward, cost, ttc_weight, ttc_cost_cap

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["crash_reward"] = reward
        if self.reward == "ttc":
            reward = reward - self.ttc_weight * self.shaping_cost(obs)
        return obs, reward, terminated, truncated, info

    def shaping_cost(self, obs: np.ndarray) -> float:
        """The planner's TTC cost of the observed scene over `ttc_cost_cap`, at most 1."""
        return min(scene_cost(self.cost, np.asarray(obs), self.env.unwrapped) / self.ttc_cost_cap, 1.0)


def scene_cost(objective, obs: np.ndarray, env) -> float:
    """The planner's objective (`pipeline.planning.objective.Objective`) of one observed scene:
    obs (V, 9) rows with the CAV first, scored as a one-step plan of keep/keep whose future is
    the scene itself (no collision reported, so only the state terms count)."""
    states = obs[:, STATE][None, None, None]  # (P=1, B=1, H=1, V, 6)
    scene = Scene(history=obs[None], edges_y=env.road_edges_y, scenario=env.scenario)
    predicted = Predicted(states, np.full((1, 1), KEEP), np.zeros((1, 1, 1), dtype=bool), scene)
    return float(objective.particle_costs(predicted, np.ones((1, 1, 1), dtype=bool))[0, 0])


class ViewObservation(gym.ObservationWrapper):
    """The env's rows -> the fixed-size view (a Box of `view.size` float32)."""

    def __init__(self, env: gym.Env, view: FixedView):
        super().__init__(env)
        self.view = view
        self.observation_space = gym.spaces.Box(-CLIP, CLIP, shape=(view.size,), dtype=np.float32)

    def observation(self, obs):
        return self.view(obs, self.env.unwrapped.road_edges_y)


def make_env(scenario, view: FixedView, seeds: Iterator[int], reward: str, cost=None, ttc_weight: float = 0.0,
             ttc_cost_cap: float = 1.0) -> gym.Env:  # fmt: skip
    """One training env: the scenario (a validated `ScenarioConfig`), seeded, rewarded, viewed."""
    env = CrashImminentEnv(config=scenario.to_dict())
    env = SeededEpisodes(env, seeds)
    env = PeerReward(env, reward, cost, ttc_weight, ttc_cost_cap)
    return ViewObservation(env, view)
