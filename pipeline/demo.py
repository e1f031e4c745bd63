"""A few seeded episodes of `CrashImminent-v0` with a keep/keep and a random policy.

    python -m pipeline.demo [--episodes 5] [--speed 20] [--family mixed]
"""

from __future__ import annotations

import argparse
from collections import Counter

import gymnasium
import numpy as np

import pipeline  # noqa: F401  (registers the env)
from pipeline.sim import ENV_ID, KEEP


def run_episode(env, seed: int, policy, rng: np.random.Generator) -> dict:
    env.reset(seed=seed)
    while True:
        _, _, terminated, truncated, info = env.step(policy(rng))
        if terminated or truncated:
            return info


def main(argv: list[str] | None = None) -> dict[str, Counter]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--speed", type=float, default=20.0)
    parser.add_argument("--family", default="mixed")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    env = gymnasium.make(ENV_ID, config={"family": args.family, "speed": args.speed})
    policies = {"keep": lambda rng: KEEP, "random": lambda rng: int(rng.integers(9))}
    summary = {}
    for name, policy in policies.items():
        rng = np.random.default_rng(args.seed)
        outcomes = Counter()
        for k in range(args.episodes):
            info = run_episode(env, args.seed + k, policy, rng)
            outcome = "success" if info["success"] else f"crash:{info['collision']}"
            outcomes[outcome] += 1
            print(f"{name:>6} seed={args.seed + k:<3} family={info['family']:<10} t={info['time_s']:.2f}s  {outcome}")
        summary[name] = outcomes
        print(f"{name:>6}: {dict(outcomes)}\n")
    return summary


if __name__ == "__main__":
    main()
