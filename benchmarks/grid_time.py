"""Wall time of a whole regulatory grid with the default planner: one process against `--jobs`
processes sharing the cells (plan_eval's `jobs`), measured in the same run, one after the other.

    python -m benchmarks.grid_time [--families r157_cut_in ...] [--pair outputs/models/fcn-retrained] [--jobs 2]

Each run is `python -m stages.plan_eval scenario=<family> predictor.artifact=<pair> jobs=<k>`
(tracking off, outputs in a temporary folder). The two runs of a family must give the same
outcome in every cell (a cell's episode depends on its seed only); the benchmark says so, or
names the cells that differ. Target: a full grid of one family in under 5 minutes on 2 cores.
Writes docs/results/grid_time.md (`--results-dir` to write elsewhere).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from pipeline.reporting.results import RESULTS_DIR, write_results_page
from pipeline.sim.families import grid_families

REPO = Path(__file__).resolve().parents[1]
TARGET_S = 300.0
COMMAND = "python -m benchmarks.grid_time"


def run_grid(family: str, pair: Path, jobs: int, out: Path) -> tuple[float, pd.DataFrame]:
    """(wall seconds, episodes.csv) of plan_eval over the whole grid of `family` on `jobs` processes."""
    run_dir = out / f"{family}-jobs{jobs}"
    cmd = [sys.executable, "-m", "stages.plan_eval", f"scenario={family}", f"predictor.artifact={pair}", f"jobs={jobs}",
           "tracking.enabled=false", f"paths.data_dir={out / 'data'}", f"paths.output_dir={out / 'outputs'}",
           f"paths.experience_dir={run_dir / 'experience'}", f"hydra.run.dir={run_dir}"]  # fmt: skip
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"error: {' '.join(cmd[1:])} exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    return seconds, pd.read_csv(run_dir / "episodes.csv", keep_default_na=False)


def differing_cells(a: pd.DataFrame, b: pd.DataFrame) -> list[str]:
    """Cells whose outcome (success, what was hit, steps) differs between two runs of one grid."""
    keys = ["cell", "success", "collision", "steps"]
    merged = a[keys].merge(b[keys], on="cell", suffixes=("_a", "_b"), how="outer")
    same = (merged["success_a"] == merged["success_b"]) & (merged["collision_a"] == merged["collision_b"]) & (merged["steps_a"] == merged["steps_b"])
    return sorted(merged.loc[~same, "cell"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--families", nargs="+", default=list(grid_families()), choices=list(grid_families()))
    parser.add_argument("--pair", type=Path, default=REPO / "outputs" / "models" / "fcn-retrained",
                        help="the default planner's predictor pair (the main job's retrained pair)")  # fmt: skip
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--results-dir", type=Path, default=RESULTS_DIR)
    args = parser.parse_args(argv)
    if not (args.pair / "manifest.json").is_file():
        raise SystemExit(f"error: --pair {args.pair}: no published pair there (manifest.json); run `bash scripts/main.sh` first")
    if args.jobs < 2:
        raise SystemExit(f"error: --jobs {args.jobs}: at least 2 (the comparison is against one process)")
    rows, cells_total = [], 0
    with tempfile.TemporaryDirectory(prefix="grid-time-") as tmp:
        for family in args.families:
            one_s, one = run_grid(family, args.pair, 1, Path(tmp))
            many_s, many = run_grid(family, args.pair, args.jobs, Path(tmp))
            differ = differing_cells(one, many)
            cells_total += len(one)
            row = {"family": family, "cells": len(one), "one": one_s, "many": many_s, "speedup": one_s / many_s,
                   "success": float(many["success"].mean()), "differ": differ}  # fmt: skip
            rows.append(row)
            print(f"{family}: {len(one)} cells, 1 process {one_s:.0f} s, {args.jobs} processes {many_s:.0f} s "
                  f"({row['speedup']:.2f}x); {'same outcome in every cell' if not differ else f'{len(differ)} cells differ: ' + ', '.join(differ)}; "
                  f"{'MET' if many_s < TARGET_S else 'MISSED'}: under {TARGET_S / 60:.0f} min", flush=True)  # fmt: skip
    lines = [
        f"The default planner (`{args.pair.name}` pair) over every cell of each grid, dry road: one process against",
        f"{args.jobs} (`jobs={args.jobs}`), one run after the other. Target: under {TARGET_S / 60:.0f} minutes a grid on 2 cores.",
        "",
        f"| family | cells | 1 process [s] | {args.jobs} processes [s] | speed-up | avoided | same outcome in every cell | under {TARGET_S / 60:.0f} min |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        same = "yes" if not r["differ"] else f"no: {', '.join(r['differ'])}"
        lines.append(f"| {r['family']} | {r['cells']} | {r['one']:.0f} | {r['many']:.0f} | {r['speedup']:.2f}x | {r['success']:.0%} | {same} | "
                     f"{'met' if r['many'] < TARGET_S else 'MISSED'} |")  # fmt: skip
    page = write_results_page("grid_time", "Regulatory grids: wall time with the default planner", "\n".join(lines),
                              command=COMMAND + (f" --families {' '.join(args.families)}" if args.families != list(grid_families()) else ""),
                              episodes=f"{cells_total} cells, each run twice (one episode a cell)", folder=args.results_dir)  # fmt: skip
    print(f"results page: {page}")
    return 0 if all(not r["differ"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
