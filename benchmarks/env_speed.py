"""Env steps per second: CrashImminent-v0 against stock highway-v0 configured alike.

    python benchmarks/env_speed.py [--steps 4000]

Both get 4 vehicles at 20 Hz (simulation and policy), a fixed action and resets when an
episode ends; measured in the same run, one after the other. Target: >= 2,000 steps/s
for ours and >= 5x highway-v0.
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import highway_env  # noqa: F401  (registers highway-v0)

import pipeline  # noqa: F401
from pipeline.sim import ENV_ID, KEEP


def steps_per_second(env, action, steps: int) -> float:
    env.reset(seed=0)
    seed = 0
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            seed += 1
            env.reset(seed=seed)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    args = parser.parse_args()

    ours = gymnasium.make(ENV_ID)
    stock = gymnasium.make(
        "highway-v0",
        config={
            "vehicles_count": 3,  # + the ego vehicle = 4
            "lanes_count": 3,
            "simulation_frequency": 20,
            "policy_frequency": 20,
            "duration": 100,
        },
    )
    # highway-v0's DiscreteMetaAction: 1 is IDLE; ours: 4 is keep/keep
    ours_sps = steps_per_second(ours, KEEP, args.steps)
    stock_sps = steps_per_second(stock, 1, args.steps)
    print(f"{'env':<22}{'steps/s':>10}{'ms/step':>10}")
    print(f"{ENV_ID:<22}{ours_sps:>10.0f}{1e3 / ours_sps:>10.3f}")
    print(f"{'highway-v0 (stock)':<22}{stock_sps:>10.0f}{1e3 / stock_sps:>10.3f}")
    print(f"ratio ours/stock: {ours_sps / stock_sps:.1f}x   (targets: >= 2000 steps/s, >= 5x)")


if __name__ == "__main__":
    main()
