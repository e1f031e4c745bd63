"""Calibration of the scenarios: crash-imminent (keep/keep always crashes) and solvable
(a search on copies of the true simulator finds an escape).

    python benchmarks/calibration.py [--seeds 100] [--jobs 2] [--out outputs/calibration.json]

For every registered family (pipeline.sim.families.FAMILIES: a new family is calibrated by
being registered) and speed in SPEEDS_MPS {15, 20, 25}: the share
of seeds 0..N-1 that crash under keep/keep, and the share for which `find_escape` finds an
action sequence that, replayed on a fresh reset, reaches the end with no collision.
Targets: 100% and >= 95%.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

from joblib import Parallel, delayed

from pipeline.sim import KEEP
from pipeline.sim.config import SPEEDS_MPS
from pipeline.sim.env import CrashImminentEnv
from pipeline.sim.families import FAMILIES
from pipeline.planning.search import escape_rate


def keep_crash_rate(family: str, speed: float, seeds) -> float:
    env = CrashImminentEnv(config={"family": family, "speed": speed})
    crashes = 0
    for seed in seeds:
        env.reset(seed=int(seed))
        while True:
            _, _, terminated, truncated, info = env.step(KEEP)
            if terminated or truncated:
                crashes += bool(info["crashed"])
                break
    return crashes / len(seeds)


def cell(family: str, speed: float, n_seeds: int) -> dict:
    seeds = list(range(n_seeds))
    start = time.perf_counter()
    escape, failed = escape_rate(family, speed, seeds)
    return {
        "family": family,
        "speed": speed,
        "seeds": n_seeds,
        "keep_crash_rate": keep_crash_rate(family, speed, seeds),
        "escape_rate": escape,
        "escape_failed_seeds": failed,
        "seconds": time.perf_counter() - start,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("outputs/calibration.json"))
    parser.add_argument("--families", nargs="+", choices=list(FAMILIES), default=list(FAMILIES))
    args = parser.parse_args()

    rows = Parallel(n_jobs=args.jobs)(
        delayed(cell)(family, int(speed), args.seeds) for family, speed in itertools.product(args.families, SPEEDS_MPS)
    )
    print("| family | speed (m/s) | seeds | keep/keep crash | escape found (true-sim search) |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['family']} | {r['speed']} | {r['seeds']} | {100 * r['keep_crash_rate']:.0f}% "
            f"| {100 * r['escape_rate']:.0f}% |"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2))
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
