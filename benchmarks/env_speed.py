"""Env steps per second: CrashImminent-v0 against stock highway-v0 configured alike.

    python -m benchmarks.env_speed [--steps 4000] [--traffic 8] [--page env_speed]

Both get 4 vehicles at 20 Hz (simulation and policy), a fixed action and resets when an
episode ends; measured in the same run, one after the other. Target: >= 2,000 steps/s
for ours and >= 5x highway-v0. Then both again with `--traffic` more vehicles (ours: the hard
preset's background traffic, `scenario.traffic_vehicles`; highway-v0: `vehicles_count`).
Target: >= 1,000 steps/s with 8 background vehicles. `--page NAME` also publishes the table as
docs/results/NAME.md (`--results-dir` elsewhere).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium
import highway_env  # noqa: F401  (registers highway-v0)

import pipeline  # noqa: F401
from pipeline.reporting.results import RESULTS_DIR, module_command, page_name, write_results_page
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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--traffic", type=int, default=8)
    parser.add_argument("--page", type=page_name, help="publish the table as docs/results/PAGE.md")
    parser.add_argument("--results-dir", type=Path, default=RESULTS_DIR)
    args = parser.parse_args(argv)

    def stock(vehicles: int):
        config = {"vehicles_count": vehicles - 1, "lanes_count": 3, "simulation_frequency": 20, "policy_frequency": 20, "duration": 100}
        return gymnasium.make("highway-v0", config=config)

    print(f"{'env':<34}{'vehicles':>9}{'steps/s':>10}{'ms/step':>10}")
    rates, rows = {}, []
    for extra in (0, args.traffic):
        # highway-v0's DiscreteMetaAction: 1 is IDLE; ours: 4 is keep/keep
        ours = steps_per_second(gymnasium.make(ENV_ID, config={"traffic_vehicles": extra}), KEEP, args.steps)
        theirs = steps_per_second(stock(4 + extra), 1, args.steps)
        rates[extra] = ours
        print(f"{ENV_ID + f' (traffic_vehicles={extra})':<34}{4 + extra:>9}{ours:>10.0f}{1e3 / ours:>10.3f}")
        print(f"{'highway-v0 (stock)':<34}{4 + extra:>9}{theirs:>10.0f}{1e3 / theirs:>10.3f}")
        print(f"{'':<34}ratio ours/stock: {ours / theirs:.1f}x")
        rows.append(f"| {4 + extra} | {ours:.0f} | {1e3 / ours:.3f} | {theirs:.0f} | {1e3 / theirs:.3f} | {ours / theirs:.1f}x |")
    targets = (f"targets: >= 2000 steps/s with 4 vehicles (measured {rates[0]:.0f}), >= 5x stock; "
               f">= 1000 steps/s with {args.traffic} background vehicles (measured {rates[args.traffic]:.0f})")
    print(targets)
    if args.page:
        body = "\n".join([
            f"{ENV_ID} against stock highway-v0 configured alike (20 Hz, a fixed action, a reset when an episode ends), "
            f"measured in the same run, one after the other; then both with {args.traffic} more vehicles "
            "(ours: `scenario.traffic_vehicles`, the hard preset's traffic; highway-v0: `vehicles_count`).",
            "",
            f"| vehicles | {ENV_ID} steps/s | ms/step | highway-v0 steps/s | ms/step | ratio |",
            "| --- | --- | --- | --- | --- | --- |",
            *rows,
            "",
            targets[0].upper() + targets[1:] + ".",
        ])  # fmt: skip
        page = write_results_page(args.page, "Environment speed", body, command=module_command("benchmarks.env_speed", argv),
                                  episodes=f"{args.steps} steps an environment and traffic setting", folder=args.results_dir)  # fmt: skip
        print(f"results page: {page}")


if __name__ == "__main__":
    main()
