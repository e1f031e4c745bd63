"""Running pipeline stages for a benchmark: a stage as a subprocess (its metrics and wall time),
or plan_eval's evaluation in this process (its metrics)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def plan_eval_config(overrides: list[str]):
    """plan_eval's config for `overrides`, composed as the stage would, with tracking off and no
    run folder (not validated)."""
    from hydra import compose, initialize_config_dir

    import pipeline.config  # noqa: F401  (registers the config schema Hydra composes against)

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        return compose("plan_eval", [*overrides, "tracking.enabled=false", "paths.run_dir=/tmp/unused"])


def evaluate_plan(overrides: list[str], models_dir: Path | str | None = None, outcomes: list | None = None) -> dict:
    """plan_eval's metrics for `overrides` (`planner=...`, `speed=...`, ...), composed as the
    stage would (`plan_eval_config`), evaluated in this process with tracking off and nothing
    written. `models_dir`: where the predictor pair is, when not the config's; `outcomes`
    collects (seed, success) per episode (`pipeline.evaluation.evaluate`)."""
    from pipeline.config import validate
    from pipeline.evaluation import evaluate

    cfg = plan_eval_config(overrides)
    models = str(models_dir) if models_dir is not None else None
    metrics, _, _ = evaluate(validate(cfg), models_dir=models, progress=False, outcomes=outcomes)
    return metrics


def run_stage(name: str, workdir: Path, run: str, *overrides: str, one_thread: bool = False) -> tuple[dict, float]:
    """`python -m stages.<name>` with every path under `workdir`, tracking off; returns the
    run's metrics.json and the seconds it took. `one_thread`: OMP/MKL on one core (no thread
    oversubscription on a shared machine)."""
    cmd = [
        sys.executable, "-m", f"stages.{name}",
        f"paths.data_dir={workdir}/data", f"paths.output_dir={workdir}/outputs",
        f"hydra.run.dir={workdir}/runs/{run}", "tracking.enabled=false", *overrides,
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"} if one_thread else None
    start = time.perf_counter()
    subprocess.run(cmd, cwd=REPO, env=env, check=True, stdout=subprocess.DEVNULL)
    elapsed = time.perf_counter() - start
    return json.loads((workdir / "runs" / run / "metrics.json").read_text()), elapsed
