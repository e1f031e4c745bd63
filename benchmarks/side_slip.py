"""How many of a run's failures are spins: replay a plan_eval experience buffer and report the
CAV's peak side slip per episode against how the episode ended.

    python -m benchmarks.side_slip data/experience/<run>.parquet [more buffers ...] [--threshold 0.15]

The observations hold no heading, so a buffer cannot show that the CAV lost yaw stability (its
body turned away from its course). Each episode is replayed on the recorded scenario (the
buffer's metadata), seed and actions; the simulator is deterministic, so the replay ends as the
episode did (checked: an episode whose replay ends otherwise is counted and reported, never
silently mixed in). Printed per buffer: outcome x (peak |side slip| > threshold) counts. Newer
plan_eval runs report the same as `cav_spin_episodes` in metrics.json; this covers older buffers.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from pipeline.data.buffer import buffer_config, read_buffer
from pipeline.evaluation import SPIN_SIDE_SLIP_RAD
from pipeline.sim.env import CrashImminentEnv


def replay(path: Path) -> pd.DataFrame:
    """One row per episode: seed, family, the recorded and the replayed outcome ('' = success),
    and the CAV's peak |side slip| [rad]."""
    frame = read_buffer(path, made_by="plan_eval")
    scenario = buffer_config(path)["scenario"]
    env = CrashImminentEnv(config=scenario)
    rows = []
    for episode, steps in frame[frame["role"] == "cav"].groupby("episode", sort=True):
        steps = steps.sort_values("step")
        seed, speed = int(steps["seed"].iloc[0]), float(steps["speed"].iloc[0])
        env.reset(seed=seed, options={"config": {"speed": speed, "family": scenario["family"]}})
        peak = 0.0
        for action in steps["action"]:
            if action < 0:  # the last row of an episode: no action taken
                break
            _, _, terminated, truncated, _ = env.step(int(action))
            peak = max(peak, abs(env.vehicle.dynamics.beta))
            if terminated or truncated:
                break
        recorded = frame.loc[(frame["episode"] == episode) & (frame["collision"] != ""), "collision"]
        rows.append(
            {"episode": int(episode), "seed": seed, "family": steps["family"].iloc[0],
             "recorded": recorded.iloc[0] if len(recorded) else "", "replayed": env.collision or "",
             "peak_side_slip_rad": peak}  # fmt: skip
        )
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("buffers", nargs="+", type=Path)
    parser.add_argument("--threshold", type=float, default=SPIN_SIDE_SLIP_RAD, help="[rad] side slip counted as a spin")
    args = parser.parse_args(argv)
    if args.threshold <= 0:
        parser.error(f"--threshold: must be positive, got {args.threshold}")
    for path in args.buffers:
        table = replay(path)
        agree = table["recorded"] == table["replayed"]
        print(f"{path}: {len(table)} episodes, replay ends as recorded in {int(agree.sum())}")
        if not agree.all():
            print("  replayed otherwise (left out below):", table.loc[~agree, "seed"].tolist())
        table = table[agree]
        spins = table["peak_side_slip_rad"] > args.threshold
        counts = pd.crosstab(table["recorded"].replace("", "success"), spins.rename(f"side slip > {args.threshold:g} rad"))
        print(counts.to_string())
        failed = table["recorded"] != ""
        print(f"  failures that spun: {int((spins & failed).sum())} of {int(failed.sum())}; successes that spun: {int((spins & ~failed).sum())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
