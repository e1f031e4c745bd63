"""train_value: learn the terminal value from the warm-up and planning experience buffers.

    python -m stages.train_value [value.artifact=...] [value.warmup=true] [value.experience=true] [paths.experience_dir=...]

Reads the warm-up buffer (unless `value.warmup=false`) and every experience buffer in
`paths.experience_dir` (unless `value.experience=false`), computes each CAV state's remaining cost with the configured planner's
own step costs and `value.crash_cost` (`pipeline.value.targets`), fits the value on all episodes
but a held-out share (`pipeline.value.training`), publishes it to `value.artifact` (`value.pt`,
`manifest.json`, one folder swapped in whole) and reports its honesty on the held-out episodes:
Spearman's rho of the predicted against the realised remaining cost. Planners use it with
`+planner/terminal_value=learned`.
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from pipeline import components
from pipeline.config import AppConfig, portable_path
from pipeline.data.buffer import BufferFileError, check_buffer_file, check_same_scenario, read_buffers
from pipeline.errors import ConfigError
from pipeline.io import target_parent
from pipeline.retraining import experience_buffers
from pipeline.stage import main_of, stage_run

log = logging.getLogger(__name__)


def buffers(app: AppConfig) -> list[Path]:
    """The buffers the value learns from: the warm-up (`value.warmup`), then the experience (`value.experience`)."""
    return ([Path(app.paths.warmup_buffer)] if app.value.warmup else []) + (experience_buffers(app) if app.value.experience else [])


def _inputs(app: AppConfig) -> None:
    if not isinstance(app.planner.get("cost"), dict):
        raise ConfigError(f"planner: {app.planner['name']} has no `cost` node, whose terms define the value's step cost; use an MPC planner")
    files = buffers(app)
    if not files:
        raise BufferFileError(f"{app.paths.experience_dir}: no experience buffers (written by plan_eval and retrain), and value.warmup=false: nothing to learn from")
    for path in files:
        check_buffer_file(path, made_by="warmup_collect" if path == Path(app.paths.warmup_buffer) else "plan_eval")
    check_same_scenario(files, app.scenario)


def _outputs(app: AppConfig) -> list[tuple[str, Path]]:
    return [("value.artifact", target_parent("value.artifact", app.value.artifact, folder=True))]


def run(cfg: DictConfig) -> dict:
    from pipeline.value.model import save_value
    from pipeline.value.training import fit_value

    with stage_run(cfg, inputs=_inputs, outputs=_outputs, publishes=["value.artifact"]) as sr:
        app = sr.cfg
        files = buffers(app)
        frame = read_buffers(files)
        objective = components.build(app.planner["cost"], "planner.cost")
        fit = fit_value(frame, objective, app.scenario, app.value, seed=app.seed)
        for epoch, loss in enumerate(fit.losses):
            sr.tracker.log_metrics({"value_train_loss": loss}, step=epoch)
        meta = {"buffers": len(files), "seed": app.seed, "planner": app.planner["name"], "experience_dir": portable_path(app.paths.experience_dir)}
        folder = save_value(fit.model, sr.targets["value.artifact"], meta)
        for path in sorted(folder.iterdir()):
            sr.tracker.log_artifact(path, "value")
        log.info("value -> %s", folder)
        metrics = {**fit.metrics, "buffers": len(files), "artifact": str(folder), "mlflow_run_id": sr.tracker.run_id or ""}
        return sr.finish(metrics)


def _summary(m: dict) -> str:
    return (
        f"value on {m['train_episodes']} episodes ({m['train_rows']} states) -> {m['artifact']}; held-out "
        f"{m['val_episodes']} episodes: Spearman rho {_number(m['val_spearman_rho'])} (predicted vs realised remaining cost), "
        f"crash Brier {m['val_crash_brier']:.3f}"
    )


def _number(value: float | None) -> str:
    return "undefined" if value is None else f"{value:.3f}"


main = main_of("train_value", run, _summary)

if __name__ == "__main__":
    main()
