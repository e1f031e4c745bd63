"""Success rate of the learned-model planner against the oracle and the baselines.

    python benchmarks/success.py [--episodes 100] [--oracle-episodes 50] [--jobs 2] [--models DIR]
                                 [--scenarios mixed side_left ... hard] [--planners mpc cem ...]
                                 [--cache DIR]

Family `mixed`, n=30, h=3, linreg, for speeds 15/20/25: `mpc` (random shooting on the learned
predictors, our cost), `mpc_paper` (the same with the authors' single-circle cost), `cem` (the
cross-entropy method on the learned predictors, same n, h and cost), `oracle`
(random shooting on copies of the true simulator, same n, h and cost: the ceiling), and the
baselines `noop`, `brake`, `idm`. All planners see the same seeds (the oracle the first
`--oracle-episodes` of them). Without --models, trains linreg on 50 warm-up episodes first.
Targets: mpc >= 95% at every speed and within 5 points of the oracle.

`--scenarios` gives one table each: a family (`scenario=<family>`), `mixed`, or `hard` (the hard
preset, `+experiment=hard`; its models must be trained on it: pass `--models`). Each rate is
printed with its Wilson 95% interval.

`--cache DIR`: each cell's metrics are written there (atomically) as soon as the cell ends, and a
cell found there is not run again, so an interrupted run (an oracle cell takes minutes) resumes
where it stopped. A cell is keyed by scenario, planner, speed, episodes and the models folder;
the code is not part of the key: empty the folder after changing it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from joblib import Parallel, delayed

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
SPEEDS = (15, 20, 25)


def train_models(workdir: Path) -> Path:
    common = [f"paths.data_dir={workdir}/data", f"paths.output_dir={workdir}/outputs", "tracking.enabled=false"]
    for stage in ("warmup_collect", "train_predictors"):
        cmd = [sys.executable, "-m", f"stages.{stage}", *common, f"hydra.run.dir={workdir}/runs/{stage}"]
        subprocess.run(cmd, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    return workdir / "outputs" / "models" / "linreg"


PLANNERS = ("mpc", "mpc_paper", "cem", "oracle", "noop", "brake", "idm")


def scenario_overrides(scenario: str) -> list[str]:
    return ["+experiment=hard"] if scenario == "hard" else [f"scenario={scenario}"]


def cache_file(cache: Path, planner: str, speed: float, episodes: int, models: Path, scenario: str) -> Path:
    """Where a cell's metrics are kept: named by its settings and a digest of the models folder."""
    digest = hashlib.sha1(str(Path(models).resolve()).encode()).hexdigest()[:10]
    return cache / f"{scenario}-{planner}-{speed:g}-{episodes}-{digest}.json"


def cell(planner: str, speed: float, episodes: int, models: Path, scenario: str = "mixed", cache: Path | None = None) -> dict:
    from benchmarks.stage_runs import evaluate_plan
    from pipeline.io import write_text_atomic

    kept = cache_file(cache, planner, speed, episodes, models, scenario) if cache is not None else None
    if kept is not None and kept.exists():
        try:
            row = json.loads(kept.read_text())
        except json.JSONDecodeError as e:
            raise ValueError(f"--cache: {kept} is not a cell's metrics ({e}); delete it to run the cell again") from None
        print(f"  {scenario} {planner} {speed:g} m/s: {100 * row['success_rate']:.0f}% of {episodes} (from {kept})", flush=True)
        return row
    start = time.perf_counter()
    overrides = [f"planner={planner}", f"speed={speed}", f"episodes={episodes}", "n=30", "h=3", *scenario_overrides(scenario)]
    metrics = evaluate_plan(overrides, models)
    seconds = time.perf_counter() - start
    print(f"  {scenario} {planner} {speed:g} m/s: {100 * metrics['success_rate']:.0f}% of {episodes} ({seconds:.0f} s)", flush=True)
    row = {"planner": planner, "speed": speed, "scenario": scenario, "seconds": seconds, **metrics}
    if kept is not None:
        write_text_atomic(kept, json.dumps(row, indent=2, default=str))
    return row


def rate(row: dict) -> str:
    """`97% [92, 99]`: the success rate and its Wilson 95% interval, in percent."""
    return f"{100 * row['success_rate']:.0f}% [{100 * row['success_ci_low']:.0f}, {100 * row['success_ci_high']:.0f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--oracle-episodes", type=int, default=50)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--models", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=REPO / "outputs" / "success_benchmark.json")
    parser.add_argument("--scenarios", nargs="+", default=["mixed"], help="families, mixed, or hard (the preset)")
    parser.add_argument("--planners", nargs="+", default=list(PLANNERS), choices=PLANNERS)
    parser.add_argument("--cache", type=Path, default=None, help="keep each cell's metrics here; reuse them on a rerun")
    args = parser.parse_args()
    if args.cache is not None:  # before any cell runs, not after the first one's minutes
        from pipeline.io import check_writable_dir

        check_writable_dir(args.cache, "--cache")
    models = args.models or train_models(Path(tempfile.mkdtemp(prefix="success-bench-")))

    planners = {p: args.oracle_episodes if p == "oracle" else args.episodes for p in args.planners}
    jobs = [(p, s, e, sc) for sc in args.scenarios for p, e in planners.items() for s in SPEEDS]
    jobs.sort(key=lambda j: j[0] != "oracle")  # the slow ones first
    rows = Parallel(n_jobs=args.jobs)(delayed(cell)(p, s, e, models, sc, args.cache) for p, s, e, sc in jobs)
    table = {(r["scenario"], r["planner"], r["speed"]): r for r in rows}

    for sc in args.scenarios:
        print(f"success rate [Wilson 95%], scenario {sc}, n=30, h=3, linreg ({models})")
        print("| planner | episodes | " + " | ".join(f"{s} m/s" for s in SPEEDS)
              + " | decision p50 (ms) | CAV peak accel (m/s^2) | steps > mu g |")  # fmt: skip
        print("|---|---|" + "---|" * len(SPEEDS) + "---|---|---|")
        for p, e in planners.items():
            cells = " | ".join(rate(table[(sc, p, s)]) for s in SPEEDS)
            p50 = max(table[(sc, p, s)]["decision_ms_p50"] for s in SPEEDS)
            peak = max(table[(sc, p, s)]["cav_peak_accel_mps2"] for s in SPEEDS)  # from recorded motion
            over = sum(table[(sc, p, s)]["cav_accel_over_limit_steps"] for s in SPEEDS)
            print(f"| {p} | {e} | {cells} | {p50:.2f} | {peak:.2f} | {over} |")
        print()
        if "mpc" not in planners or "oracle" not in planners:
            continue
        for s in SPEEDS:
            mpc, oracle = table[(sc, "mpc", s)]["success_rate"], table[(sc, "oracle", s)]["success_rate"]
            print(
                f"{sc} {s} m/s: mpc {100 * mpc:.0f}% (target >= 95%: {'yes' if mpc >= 0.95 else 'NO'}), "
                f"oracle {100 * oracle:.0f}%, gap {100 * (oracle - mpc):+.0f} points (target <= 5: {'yes' if oracle - mpc <= 0.05 else 'NO'})"
            )
        print()
    from pipeline.io import write_text_atomic

    write_text_atomic(args.out, json.dumps(rows, indent=2, default=str))
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
