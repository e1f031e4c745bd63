"""MLflow bookkeeping for Hydra multiruns: one experiment and one parent run per sweep.

`MlflowSweepCallback.on_multirun_start` runs in the parent process before any job: it creates
the tracking database, the sweep's experiment (named after the sweep directory, so every job
of one sweep lands in one experiment) and a parent run, and hands their ids to the jobs
through the environment (MLFLOW_EXPERIMENT_ID, CRASH_AVOIDANCE_PARENT_RUN_ID). Parallel
workers then only ever open child runs in an existing database: a brand-new database hit by
several workers at once fails with an alembic migration error.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from pipeline.tracking import PARENT_RUN_ENV, Tracker

SWEEP_TAG = "sweep_dir"


def sweep_experiment_name(base: str, stage: str, sweep_dir: str) -> str:
    return f"{base}/{stage}-sweep/{Path(sweep_dir).name}"


class MlflowSweepCallback(Callback):
    def __init__(self) -> None:
        self._run = None

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        tracking = config.tracking
        if not tracking.enabled:
            return
        sweep_dir = str(config.hydra.sweep.dir)
        name = sweep_experiment_name(tracking.experiment, config.stage, sweep_dir)
        tracker = Tracker(tracking.uri, name, tracking.artifact_root)
        mlflow = tracker.client()
        exp_id = tracker.experiment_id()
        overrides = list(config.hydra.overrides.task)
        self._run = mlflow.start_run(
            experiment_id=exp_id,
            run_name=f"sweep {Path(sweep_dir).name}",
            tags={"stage": f"{config.stage}-sweep", SWEEP_TAG: sweep_dir, "overrides": " ".join(overrides)},
        )
        os.environ["MLFLOW_EXPERIMENT_ID"] = exp_id
        os.environ[PARENT_RUN_ENV] = self._run.info.run_id
        os.environ["CRASH_AVOIDANCE_SWEEP_EXPERIMENT"] = name  # the parent run stays open until the sweep ends

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        if self._run is None:
            return
        import mlflow

        mlflow.end_run(status="FINISHED")
        for key in ("MLFLOW_EXPERIMENT_ID", PARENT_RUN_ENV, "CRASH_AVOIDANCE_SWEEP_EXPERIMENT"):
            os.environ.pop(key, None)
        self._run = None
