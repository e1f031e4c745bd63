"""Run seeded episodes of CrashImminent-v0 with a policy and record every transition."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from pipeline.data.recorder import EpisodeRecorder
from pipeline.sim import N_ACTIONS
from pipeline.sim.config import ScenarioConfig
from pipeline.sim.env import CrashImminentEnv

WARMUP_SEED_OFFSET = 1_000_000  # warm-up episodes never share a reset seed with evaluation ones
SEEDS_PER_BASE = 10_000_000


def episode_seeds(seed: int, count: int, offset: int = 0) -> np.ndarray:
    """Reset seeds for `count` episodes from the config's one `seed` (disjoint per offset)."""
    return seed * SEEDS_PER_BASE + offset + np.arange(count)


class Policy(Protocol):
    def reset(self, env: CrashImminentEnv, obs: np.ndarray) -> None: ...

    def act(self, env: CrashImminentEnv, obs: np.ndarray) -> int: ...


class RandomPolicy:
    """Uniformly random action each step (Algorithm 1, #1)."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def reset(self, env, obs) -> None:
        pass

    def act(self, env, obs) -> int:
        return int(self.rng.integers(N_ACTIONS))


@dataclass
class EpisodeResult:
    seed: int
    family: str
    speed: float
    success: bool
    collision: str | None
    steps: int


def run_episodes(
    scenario: ScenarioConfig,
    policy: Policy,
    seeds: Sequence[int],
    *,
    speeds: Sequence[float] | None = None,
    families: Sequence[str] | None = None,
    recorder: EpisodeRecorder | None = None,
    on_step: Callable[[CrashImminentEnv, np.ndarray, int], None] | None = None,
    progress: bool | None = None,
    desc: str = "episodes",
    render_mode: str | None = None,
    configs: Sequence[Mapping] | None = None,
    reseed: Callable[[int], None] | None = None,
) -> list[EpisodeResult]:
    """Run one episode per seed. Episode k uses speeds[k % S] and families[(k // S) % F]
    when given (else the scenario's own speed and family), and `configs[k]` on top when given
    (the cell of a grid family, `{"<family>": {"cell": id}}`). `reseed(seed)`, if given, is
    called before each episode's `policy.reset` (to give its policy the episode's own draws)."""
    speeds = list(speeds or [scenario.speed])
    families = list(families or [scenario.family])
    if configs is not None and len(configs) != len(seeds):
        raise ValueError(f"configs: one per seed, got {len(configs)} for {len(seeds)} seeds")
    base = scenario.merged(configs[0]).to_dict() if configs else scenario.to_dict()
    env = CrashImminentEnv(config=base, render_mode=render_mode)
    results = []
    for k, seed in enumerate(tqdm(seeds, desc=desc, disable=(not progress) if progress is not None else None)):
        speed = float(speeds[k % len(speeds)])
        family = families[(k // len(speeds)) % len(families)]
        episode_config = {"speed": speed, "family": family, **(configs[k] if configs else {})}
        obs, info = env.reset(seed=int(seed), options={"config": episode_config})
        if reseed is not None:
            reseed(int(seed))
        policy.reset(env, obs)
        if recorder is not None:
            recorder.start(
                obs,
                seed=int(seed),
                family=info["family"],
                speed=speed,
                scenario_params=info["scenario_params"],
                ids=info["vehicle_ids"],
                roles=info["roles"],
            )
        while True:
            action = policy.act(env, obs)
            obs, _, terminated, truncated, info = env.step(action)
            if recorder is not None:
                recorder.step(action, obs, ids=info["vehicle_ids"], roles=info["roles"])
            if on_step is not None:
                on_step(env, obs, action)
            if terminated or truncated:
                break
        if recorder is not None:
            recorder.end(info["collision"])
        results.append(EpisodeResult(int(seed), info["family"], speed, bool(info["success"]), info["collision"], env.steps))
    return results


def results_frame(results: Sequence[EpisodeResult]) -> pd.DataFrame:
    return pd.DataFrame([r.__dict__ for r in results])
