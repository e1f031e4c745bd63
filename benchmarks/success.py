"""Success rate of the learned-model planner against the oracle and the baselines.

    python benchmarks/success.py [--episodes 100] [--oracle-episodes 50] [--jobs 2] [--models DIR]

Family `mixed`, n=30, h=3, linreg, for speeds 15/20/25: `mpc` (random shooting on the learned
predictors, our cost), `mpc_paper` (the same with the authors' single-circle cost), `cem` (the
cross-entropy method on the learned predictors, same n, h and cost), `oracle`
(random shooting on copies of the true simulator, same n, h and cost: the ceiling), and the
baselines `noop`, `brake`, `idm`. All planners see the same seeds (the oracle the first
`--oracle-episodes` of them). Without --models, trains linreg on 50 warm-up episodes first.
Targets: mpc >= 95% at every speed and within 5 points of the oracle.
"""

from __future__ import annotations

import argparse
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


def cell(planner: str, speed: float, episodes: int, models: Path) -> dict:
    from hydra import compose, initialize_config_dir

    from pipeline.config import validate
    from pipeline.evaluation import evaluate

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(
            "plan_eval",
            [f"planner={planner}", f"speed={speed}", f"episodes={episodes}", "n=30", "h=3", "scenario=mixed",
             "tracking.enabled=false", "paths.run_dir=/tmp/unused"],
        )  # fmt: skip
    start = time.perf_counter()
    metrics, _, _ = evaluate(validate(cfg), models_dir=str(models), progress=False)
    return {"planner": planner, "speed": speed, "seconds": time.perf_counter() - start, **metrics}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--oracle-episodes", type=int, default=50)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--models", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=REPO / "outputs" / "success_benchmark.json")
    args = parser.parse_args()
    models = args.models or train_models(Path(tempfile.mkdtemp(prefix="success-bench-")))

    planners = {"mpc": args.episodes, "mpc_paper": args.episodes, "cem": args.episodes, "oracle": args.oracle_episodes,
                "noop": args.episodes, "brake": args.episodes, "idm": args.episodes}  # fmt: skip
    jobs = [(p, s, e) for p, e in planners.items() for s in SPEEDS]
    jobs.sort(key=lambda j: j[0] != "oracle")  # the slow ones first
    rows = Parallel(n_jobs=args.jobs)(delayed(cell)(p, s, e, models) for p, s, e in jobs)
    table = {(r["planner"], r["speed"]): r for r in rows}

    print(f"success rate, family mixed, n=30, h=3, linreg ({models})")
    print("| planner | episodes | " + " | ".join(f"{s} m/s" for s in SPEEDS)
          + " | decision p50 (ms) | CAV peak accel (m/s^2) | steps > mu g |")
    print("|---|---|" + "---|" * len(SPEEDS) + "---|---|---|")
    for p, e in planners.items():
        cells = " | ".join(f"{100 * table[(p, s)]['success_rate']:.0f}%" for s in SPEEDS)
        p50 = max(table[(p, s)]["decision_ms_p50"] for s in SPEEDS)
        peak = max(table[(p, s)]["cav_peak_accel_mps2"] for s in SPEEDS)  # from recorded motion
        over = sum(table[(p, s)]["cav_accel_over_limit_steps"] for s in SPEEDS)
        print(f"| {p} | {e} | {cells} | {p50:.2f} | {peak:.2f} | {over} |")
    print()
    for s in SPEEDS:
        mpc, oracle = table[("mpc", s)]["success_rate"], table[("oracle", s)]["success_rate"]
        print(
            f"{s} m/s: mpc {100 * mpc:.0f}% (target >= 95%: {'yes' if mpc >= 0.95 else 'NO'}), "
            f"oracle {100 * oracle:.0f}%, gap {100 * (oracle - mpc):+.0f} points (target <= 5: {'yes' if oracle - mpc <= 0.05 else 'NO'})"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2, default=str))
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
