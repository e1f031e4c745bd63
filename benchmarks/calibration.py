"""Calibration of the scenarios: crash-imminent (keep/keep always crashes) and solvable
(a search on copies of the true simulator finds an escape).

    python -m benchmarks.calibration [--seeds 100] [--escape-seeds N] [--jobs 2] [--out outputs/calibration.json]
                                     [--families F ...] [--speeds 15 20 25] [--preset hard] [--reactive DELAY_S]
                                     [--seed S] [--page NAME [--results-dir docs/results]]

For every stochastic family (pipeline.sim.families.stochastic_families(): a new one is calibrated by
being registered) and speed in SPEEDS_MPS {15, 20, 25}: the share
of seeds 0..N-1 that crash under keep/keep, and the share for which `find_escape` finds an
action sequence that, replayed on a fresh reset, reaches the end with no collision.
Targets: 100% and >= 95%. `--escape-seeds` runs the (much slower) escape search on the first N
seeds only (default: all of `--seeds`).

`--preset hard` calibrates the hard preset instead (`conf/experiment/hard.yaml`: its scenario
keys, `mixed` over every family, 8 background vehicles, sensor noise) at each speed.
What each family demands of a model-free driver is a plan_eval comparison, not a calibration:
`EXTRA="scenario=<family>" bash benchmarks/planners.sh brake idm`.
`--reactive DELAY_S` starts the search only DELAY_S after the error becomes visible (the CAV
keeps on until then: `pipeline.planning.search.keep_until_error`): whether a driver who reacts
to what it sees, and does not know the scripted timing, can still escape. The search from the
first step (the default) is the calibration's; the oracle planner has the same foreknowledge.
`--seed S` calibrates the episodes `plan_eval seed=S` runs (its reset seeds
`pipeline.collect.episode_seeds(S, N)`) instead of seeds 0..N-1: with `--families mixed` or
`--preset hard` and `--reactive 0`, the ceiling of a reactive driver on the very episodes a
plan_eval row was measured on.
`--page NAME` publishes the table, with Wilson 95% intervals, as docs/results/NAME.md.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

from joblib import Parallel, delayed
from omegaconf import OmegaConf
from tqdm.auto import tqdm

from pipeline.collect import episode_seeds
from pipeline.io import write_text_atomic
from pipeline.reporting.results import RESULTS_DIR, module_command, page_name, write_results_page
from pipeline.sim import KEEP
from pipeline.sim.config import SPEEDS_MPS
from pipeline.sim.env import CrashImminentEnv
from pipeline.sim.families import MIXED, stochastic_families
from pipeline.planning.search import escape_rate
from pipeline.stats import wilson_interval

REPO = Path(__file__).resolve().parents[1]
PRESETS = ("hard",)


def preset_scenario(name: str) -> dict:
    """The scenario keys of `conf/experiment/<name>.yaml` (family included)."""
    node = OmegaConf.load(REPO / "conf" / "experiment" / f"{name}.yaml")
    return OmegaConf.to_container(node["scenario"])


def keep_crash_rate(family: str, speed: float, seeds, scenario: dict | None = None) -> float:
    env = CrashImminentEnv(config={**(scenario or {}), "family": family, "speed": speed})
    crashes = 0
    for seed in seeds:
        env.reset(seed=int(seed))
        while True:
            _, _, terminated, truncated, info = env.step(KEEP)
            if terminated or truncated:
                crashes += bool(info["crashed"])
                break
    return crashes / len(seeds)


def drawn_families(family: str, speed: float, seeds, scenario: dict | None = None) -> list[str]:
    """The family each of `seeds` runs (`mixed` draws one per reset seed)."""
    env = CrashImminentEnv(config={**(scenario or {}), "family": family, "speed": speed})
    drawn = []
    for seed in seeds:
        env.reset(seed=int(seed))
        drawn.append(env.family)
    return drawn


def escape_failures(family: str, speed: float, seeds, scenario: dict, reactive_delay_s: float | None = None) -> list[int]:
    """The `seeds` for which no escape is found (one joblib task: a chunk of a cell's seeds)."""
    return escape_rate(family, speed, seeds, scenario, reactive_delay_s)[1]


def cells(
    grid: list[tuple[str, int]],
    n_seeds: int,
    n_escape_seeds: int | None = None,
    preset: str | None = None,
    jobs: int = 2,
    chunk: int = 5,
    reactive_delay_s: float | None = None,
    seed: int | None = None,
) -> list[dict]:
    """One row per (family, speed) cell, over reset seeds 0..n_seeds-1, or over the first
    `n_seeds` episodes of plan_eval's `seed`. The escape search, by far the slowest part, runs in
    joblib tasks of `chunk` seeds, so `jobs` workers stay busy whatever the number of cells."""
    seeds = [int(s) for s in episode_seeds(seed, n_seeds)] if seed is not None else list(range(n_seeds))
    escape_seeds = seeds[: n_escape_seeds if n_escape_seeds is not None else n_seeds]
    scenario = preset_scenario(preset) if preset else {}
    chunks = [escape_seeds[i : i + chunk] for i in range(0, len(escape_seeds), chunk)]
    start = time.perf_counter()
    tasks = Parallel(n_jobs=jobs, return_as="generator")(
        delayed(escape_failures)(family, speed, part, scenario, reactive_delay_s) for family, speed in grid for part in chunks
    )
    bar = tqdm(tasks, total=len(grid) * len(chunks), desc=f"escape search, {len(grid)} cells x {len(escape_seeds)} seeds", unit="task")
    failures = list(bar)  # in task order (the generator keeps it)
    seconds = (time.perf_counter() - start) / max(len(grid), 1)
    rows = []
    for i, (family, speed) in enumerate(grid):
        failed = sorted(seed for part in failures[i * len(chunks) : (i + 1) * len(chunks)] for seed in part)
        row = {
            "family": f"{preset} ({family})" if preset else family,
            "speed": speed,
            "seeds": n_seeds,
            "escape_seeds": len(escape_seeds),
            "keep_crash_rate": keep_crash_rate(family, speed, seeds, scenario),
            "escape_rate": 1.0 - len(failed) / len(escape_seeds) if escape_seeds else float("nan"),
            "escape_failed_seeds": failed,
            "escape_failed_families": drawn_families(family, speed, failed, scenario),
            "reactive_delay_s": reactive_delay_s,  # None: the search from the first step
            "plan_eval_seed": seed,  # None: reset seeds 0..seeds-1
        }
        row["escape_search_seconds"] = seconds  # a cell's share of the parallel search's wall time
        rows.append(row)
    return rows


def _with_interval(rate: float, n: int) -> str:
    """`rate` of `n` seeds with its Wilson 95% interval ("not run" for no seeds)."""
    if n == 0 or rate != rate:
        return "not run"
    low, high = wilson_interval(round(rate * n), n)
    return f"{100 * rate:.0f}% ({100 * low:.0f}-{100 * high:.0f}%) of {n}"


def table(rows: list[dict], search: str) -> list[str]:
    """The cells as markdown: keep/keep crash rate and escape rate with Wilson 95% intervals."""
    lines = [f"| family | speed (m/s) | keep/keep crash | escape found, {search} | seeds without an escape |", "|---|---|---|---|---|"]
    for r in rows:
        drawn = r.get("escape_failed_families") or [None] * len(r["escape_failed_seeds"])
        failed = ", ".join(f"{seed} ({family})" if family and family not in r["family"] else str(seed)
                           for seed, family in zip(r["escape_failed_seeds"], drawn))  # fmt: skip
        failed = failed or ("none" if r["escape_seeds"] else "-")
        lines.append(f"| {r['family']} | {r['speed']} | {_with_interval(r['keep_crash_rate'], r['seeds'])} "
                     f"| {_with_interval(r['escape_rate'], r['escape_seeds'])} | {failed} |")  # fmt: skip
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--escape-seeds", type=int, default=None)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("outputs/calibration.json"))
    parser.add_argument("--families", nargs="+", choices=[*stochastic_families(), MIXED], default=list(stochastic_families()),
                        help=f"families to calibrate (default: every stochastic one; {MIXED}: one drawn per seed, as plan_eval draws it)")  # fmt: skip
    parser.add_argument("--speeds", nargs="+", type=int, choices=[int(s) for s in SPEEDS_MPS], default=[int(s) for s in SPEEDS_MPS])
    parser.add_argument("--preset", choices=PRESETS, default=None, help="calibrate a preset (mixed over its families)")
    parser.add_argument("--reactive", type=float, default=None, metavar="DELAY_S",
                        help="search only DELAY_S after the error becomes visible (keep/keep until then)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=None, metavar="S",
                        help="the episodes plan_eval runs with seed=S instead of reset seeds 0..N-1")  # fmt: skip
    parser.add_argument("--page", type=page_name, help="publish the table as docs/results/PAGE.md")
    parser.add_argument("--results-dir", type=Path, default=RESULTS_DIR)
    args = parser.parse_args(argv)
    if args.reactive is not None and args.reactive < 0:
        parser.error(f"--reactive: must be >= 0 s, got {args.reactive}")
    if args.seed is not None and args.seed < 0:
        parser.error(f"--seed: must be >= 0, got {args.seed}")
    if args.seeds < 1 or (args.escape_seeds is not None and not 0 <= args.escape_seeds <= args.seeds):
        parser.error(f"--seeds must be >= 1 and --escape-seeds in [0, --seeds], got {args.seeds} and {args.escape_seeds}")

    families = [preset_scenario(args.preset)["family"]] if args.preset else args.families
    start = time.perf_counter()
    rows = cells(
        [(family, int(speed)) for family, speed in itertools.product(families, args.speeds)],
        args.seeds, args.escape_seeds, args.preset, jobs=args.jobs, reactive_delay_s=args.reactive,
        seed=args.seed,
    )
    minutes = (time.perf_counter() - start) / 60
    search = "true-sim search" if args.reactive is None else f"search from {args.reactive:g} s after the error shows"
    lines = table(rows, search)
    print("\n".join(lines))
    write_text_atomic(args.out, json.dumps(rows, indent=2))
    print(f"written {args.out}")
    if args.page:
        when = ("from the first step, with the scripted timing known" if args.reactive is None else
                f"only {args.reactive:g} s after the error shows (the CAV keeps on until then), as a driver who reacts")  # fmt: skip
        which = (f"Seeds 0-{args.seeds - 1}" if args.seed is None else
                 f"The {args.seeds} episodes plan_eval runs with seed={args.seed} (reset seeds {int(episode_seeds(args.seed, 1)[0])} + 0-{args.seeds - 1})")  # fmt: skip
        body = "\n".join([
            f"{which} of each cell ({args.preset + ' preset' if args.preset else 'default ranges'}): "
            "the share in which keep/keep crashes (target 100%: the scenarios are crash-imminent), and the "
            "share in which a search on copies of the true simulator finds an action sequence that, replayed on a "
            f"fresh reset, ends with no collision (target >= 95%: they are solvable); the search starts {when}. "
            f"Wall time {minutes:.1f} min with {args.jobs} workers.",
            "",
            *lines,
        ])  # fmt: skip
        page = write_results_page(args.page, "Scenario calibration: crash-imminent and solvable", body, command=module_command("benchmarks.calibration", argv),
                                  episodes=f"{args.seeds} seeds a cell ({len(rows)} cells)", folder=args.results_dir)  # fmt: skip
        print(f"results page: {page}")


if __name__ == "__main__":
    main()
