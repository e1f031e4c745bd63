"""A 12-job sweep through a local Ray cluster against the joblib launcher, in one run.

    python benchmarks/launchers.py [--episodes 5]

Starts a Ray head on 127.0.0.1 (2 CPUs), runs speed=15,20,25 x n=5,10,20,30 (h=1, linreg,
the same seeds) once with hydra/launcher=ray against its address and once with the default
joblib launcher, each into its own fresh MLflow database, then prints both success rates per
cell (they must be equal) and the wall time per job of each launcher (the Ray overhead).
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RAY_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "token"}
GRID = ["speed=15,20,25", "n=5,10,20,30", "h=1"]  # h=1: success varies by cell, so equality means something


def env() -> dict:
    e = {k: v for k, v in os.environ.items() if not k.startswith(("MLFLOW_", "RAY_", "CRASH_AVOIDANCE_"))}
    return {**e, **RAY_ENV}


def run(cmd: list[str], **kw) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, cwd=REPO, env=env(), check=True, capture_output=True, text=True, **kw)
    return time.perf_counter() - start


def sweep(work: Path, name: str, episodes: int, models: Path, launcher: list[str]) -> tuple[float, dict]:
    out = work / name
    (out / "models").mkdir(parents=True)
    os.symlink(models, out / "models" / "linreg")
    seconds = run([sys.executable, "-m", "stages.plan_eval", "-m", *launcher, *GRID, f"episodes={episodes}",
                   f"paths.output_dir={out}", f"paths.data_dir={out}/data", f"hydra.sweep.dir={out}/sweep"])  # fmt: skip
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{out}/mlflow.db")
    exp = next(e for e in mlflow.search_experiments() if "-sweep/" in e.name)
    runs = mlflow.search_runs(experiment_ids=[exp.experiment_id])
    runs = runs[runs["tags.mlflow.parentRunId"].notna()]
    cells = {(float(r["params.speed"]), int(r["params.n"])): r["metrics.success_rate"] for _, r in runs.iterrows()}
    return seconds, cells


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="launchers-"))
    common = [f"paths.data_dir={work}/train/data", f"paths.output_dir={work}/train/outputs", "tracking.enabled=false"]
    for stage in ("warmup_collect", "train_predictors"):
        run([sys.executable, "-m", f"stages.{stage}", *common, f"hydra.run.dir={work}/train/{stage}"])
    models = work / "train/outputs/models/linreg"

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ray_tmp = tempfile.mkdtemp(prefix="ray", dir="/tmp")
    run(["ray", "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2",
         "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={ray_tmp}"])  # fmt: skip
    try:
        t_ray, ray_cells = sweep(work, "ray", args.episodes, models, ["hydra/launcher=ray", f"hydra.launcher.ray.init.address=127.0.0.1:{port}"])
    finally:
        run(["ray", "stop", "--force"])
    t_job, job_cells = sweep(work, "joblib", args.episodes, models, [])

    print(f"12 jobs ({args.episodes} episodes each, h=1, linreg), same seeds")
    print(f"{'speed':>6}{'n':>4}{'ray':>8}{'joblib':>8}")
    for key in sorted(job_cells):
        print(f"{key[0]:>6g}{key[1]:>4}{ray_cells.get(key, float('nan')):>8.2f}{job_cells[key]:>8.2f}")
    same = ray_cells == job_cells
    print(f"\nsame success rate in every cell: {'yes' if same else 'NO'} ({len(ray_cells)} ray / {len(job_cells)} joblib cells)")
    print(f"wall time: ray {t_ray:.1f} s ({t_ray / 12:.2f} s/job), joblib {t_job:.1f} s ({t_job / 12:.2f} s/job); "
          f"ray overhead {(t_ray - t_job) / 12:+.2f} s per job ({t_ray / t_job:.2f}x), cluster start excluded")  # fmt: skip


if __name__ == "__main__":
    main()
