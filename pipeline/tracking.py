"""Experiment tracking behind one small service object (MLflow inside).

Stages call `Tracker.run(...)` as a context manager and log through it; nothing else in the
package imports mlflow. The tracking URI comes from the config (`tracking.uri`, which reads
MLFLOW_TRACKING_URI when set, else a sqlite file under `paths.output_dir`). Experiments this
project creates keep their artifacts under `tracking.artifact_root`, not the working directory;
with an http(s) tracking server the server stores them (`mlflow server` proxies artifacts).

Inside a sweep, the parent process creates the experiment and a parent run first and hands
their ids to the jobs through MLFLOW_EXPERIMENT_ID / CRASH_AVOIDANCE_PARENT_RUN_ID (see
`pipeline.sweep`); a job then opens a child run. Jobs on machines that do not inherit the
parent's environment (an existing Ray or Slurm cluster) find both from their sweep directory:
the experiment is named after it and the parent run carries it as a tag.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator, Mapping
from pathlib import Path

PARENT_RUN_ENV = "CRASH_AVOIDANCE_PARENT_RUN_ID"


def _flatten(d: Mapping, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, f"{key}."))
        else:
            out[key] = v
    return out


class Tracker:
    """Logs one stage run. With `enabled=False` every call is a no-op."""

    def __init__(self, uri: str, experiment: str, artifact_root: str, enabled: bool = True):
        self.uri, self.experiment, self.artifact_root, self.enabled = uri, experiment, artifact_root, enabled
        self._mlflow = None
        self.run_id: str | None = None

    @classmethod
    def from_config(cls, tracking) -> "Tracker":
        return cls(tracking.uri, tracking.experiment, tracking.artifact_root, tracking.enabled)

    def client(self):
        """The configured `mlflow` module (imported on first use: it costs ~1 s)."""
        if self._mlflow is None:
            import mlflow

            if self.uri.startswith("sqlite:///"):
                Path(self.uri.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
            mlflow.set_tracking_uri(self.uri)
            self._mlflow = mlflow
        return self._mlflow

    def experiment_id(self) -> str:
        mlflow = self.client()
        if os.environ.get("MLFLOW_EXPERIMENT_ID"):
            return os.environ["MLFLOW_EXPERIMENT_ID"]
        exp = mlflow.get_experiment_by_name(self.experiment)
        if exp is not None:
            return exp.experiment_id
        if self.uri.startswith(("http://", "https://")):
            artifact_location = None  # the server stores (proxies) artifacts: workers need no shared disk
        elif "://" in self.artifact_root:
            artifact_location = self.artifact_root
        else:
            artifact_location = Path(self.artifact_root).resolve().as_uri()
        try:
            return mlflow.create_experiment(self.experiment, artifact_location=artifact_location)
        except Exception:  # noqa: BLE001 - created meanwhile by another process
            exp = mlflow.get_experiment_by_name(self.experiment)
            if exp is None:
                raise
            return exp.experiment_id

    def _sweep_parent(self, sweep_dir: str, stage: str) -> tuple[str, str] | None:
        """(experiment id, parent run id) of the sweep that owns `sweep_dir`, if tracked."""
        from pipeline.sweep import SWEEP_TAG, sweep_experiment_name

        mlflow = self.client()
        exp = mlflow.get_experiment_by_name(sweep_experiment_name(self.experiment, stage, sweep_dir))
        if exp is None:
            return None
        runs = mlflow.search_runs(
            experiment_ids=[exp.experiment_id], filter_string=f"tags.{SWEEP_TAG} = '{sweep_dir}'", output_format="list"
        )
        return (exp.experiment_id, runs[0].info.run_id) if runs else None

    @contextlib.contextmanager
    def run(self, name: str, tags: Mapping[str, str] | None = None, sweep_dir: str | None = None) -> Iterator["Tracker"]:
        """Open a run; `sweep_dir` (a multirun job's) makes it a child of that sweep's parent run."""
        if not self.enabled:
            yield self
            return
        mlflow = self.client()
        parent = os.environ.get(PARENT_RUN_ENV)
        if parent or not sweep_dir:
            exp_id = self.experiment_id()
        else:
            found = self._sweep_parent(sweep_dir, name)
            exp_id, parent = found if found else (self.experiment_id(), None)
        all_tags = dict(tags or {})
        if parent:
            all_tags["mlflow.parentRunId"] = parent
        with mlflow.start_run(experiment_id=exp_id, run_name=name, tags=all_tags) as active:
            self.run_id = active.info.run_id
            yield self

    def log_params(self, params: Mapping) -> None:
        if self.enabled:
            flat = {k: ("" if v is None else v) for k, v in _flatten(params).items()}
            self.client().log_params({k: str(v)[:6000] for k, v in flat.items()})

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        if self.enabled:
            numeric = {k: float(v) for k, v in metrics.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
            self.client().log_metrics(numeric, step=step)

    def log_artifact(self, path: Path | str, artifact_path: str | None = None) -> None:
        if self.enabled and Path(path).exists():
            self.client().log_artifact(str(path), artifact_path=artifact_path)

    def log_dict(self, d: Mapping, name: str) -> None:
        if self.enabled:
            self.client().log_text(json.dumps(d, indent=2, default=str), name)
