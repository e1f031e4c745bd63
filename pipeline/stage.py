"""What every stage does around its work: validate the config first, open a tracked run,
write `metrics.json` (flat JSON, atomically) in the run directory and log the same to MLflow."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from pipeline.config import AppConfig, validate
from pipeline.io import atomic_path
from pipeline.tracking import Tracker

LOGGED_PARAMS = ("stage", "speed", "n", "h", "episodes", "seed", "window")


def write_json_atomic(path: Path, payload: dict) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(payload, indent=2, sort_keys=True))
    return path


@dataclass
class StageRun:
    cfg: AppConfig
    run_dir: Path
    tracker: Tracker

    def finish(self, metrics: dict) -> dict:
        """Write metrics.json (flat) and log it; returns the metrics."""
        bad = [k for k, v in metrics.items() if isinstance(v, (dict, list))]
        if bad:
            raise TypeError(f"metrics must be flat, got nested values for {bad}")
        path = write_json_atomic(self.run_dir / "metrics.json", metrics)
        self.tracker.log_metrics(metrics)
        self.tracker.log_artifact(path)
        return metrics


def params_of(cfg: AppConfig, extra: dict | None = None) -> dict:
    params = {k: getattr(cfg, k) for k in LOGGED_PARAMS}
    params["family"] = cfg.scenario.family
    params["predictor"] = cfg.predictor.kind
    params.update({f"predictor.{k}": v for k, v in vars(cfg.predictor).items() if k != "artifact"})
    params.update(extra or {})
    return params


def _sweep_dir() -> str | None:
    """The sweep directory when running as a Hydra multirun job, else None."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized():
        return None
    hc = HydraConfig.get()
    return str(hc.sweep.dir) if hc.mode == RunMode.MULTIRUN else None


@contextlib.contextmanager
def stage_run(cfg: DictConfig, extra_params: dict | None = None) -> Iterator[StageRun]:
    """Validate `cfg` (before any work), then open the tracked run of this stage."""
    app = validate(cfg)
    run_dir = Path(app.paths.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    tracker = Tracker.from_config(app.tracking)
    with tracker.run(name=app.stage, tags={"stage": app.stage}, sweep_dir=_sweep_dir()):
        tracker.log_params(params_of(app, extra_params))
        resolved = OmegaConf.to_yaml(cfg)
        (run_dir / "config.resolved.yaml").write_text(resolved)
        tracker.log_artifact(run_dir / "config.resolved.yaml")
        yield StageRun(app, run_dir, tracker)
