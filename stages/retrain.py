"""retrain: refit the predictors on warm-up + planning experience and measure the change.

    python -m stages.retrain [retrain.rounds=2] [retrain.from_scratch=false] [retrain.eval_episodes=20]

Algorithm 1's last line, for `retrain.rounds` rounds (`pipeline/retraining.py`): each round
drives the planner with the current pair at the collection speeds and seeds, adds those
transitions to `paths.experience_dir` and refits f_CAV and f_HDV on the warm-up plus every
experience buffer there (from the previous weights, or from scratch). `retrain.rounds=0` refits
once on the buffers plan_eval already wrote there. The last pair goes to a new folder beside the
old one (`retrain.artifact`, with a numeric suffix if it exists: never the model a finished run
used); both pairs are then compared: prediction error on the same validation episodes, and
plan_eval success on the same seeds.
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from pipeline.config import AppConfig, portable_path
from pipeline.data.buffer import BufferFileError, check_buffer_file, check_same_scenario
from pipeline.evaluation import success_before_after
from pipeline.io import target_parent
from pipeline.predictors.artifact import load_pair, pair_id_of
from pipeline.predictors.source import describe_models
from pipeline.retraining import experience_buffers, run_rounds
from pipeline.stage import main_of, stage_run
from pipeline.training import AGENTS, error_changes, evaluate_agent, log_pair, save_artifacts, save_figures

log = logging.getLogger(__name__)


def experience_files(app: AppConfig) -> list[Path]:
    files = experience_buffers(app)
    if not files:
        raise BufferFileError(f"{app.paths.experience_dir}: no experience buffers (they are written by the `plan_eval` stage)")
    return files


def _inputs(app: AppConfig) -> None:
    check_buffer_file(app.paths.warmup_buffer, made_by="warmup_collect", min_episodes=2)
    existing = experience_files(app) if app.retrain.rounds == 0 else experience_buffers(app)
    for path in existing:
        check_buffer_file(path, made_by="plan_eval")
    check_same_scenario([app.paths.warmup_buffer, *existing], app.scenario, mix=app.retrain.mix)


def _outputs(app: AppConfig) -> list[tuple[str, Path]]:
    folders = [("retrain.artifact", target_parent("retrain.artifact", app.retrain.artifact, folder=True))]
    if app.retrain.rounds:
        folders.append(("paths.experience_dir", Path(app.paths.experience_dir)))
    return folders


def _model(app: AppConfig) -> dict:
    return describe_models(app.predictor, app.paths, app.tracking, app.window)


def run(cfg: DictConfig) -> dict:
    with stage_run(cfg, inputs=_inputs, outputs=_outputs, publishes=["retrain.artifact"], model=_model) as sr:
        app, rt = sr.cfg, sr.cfg.retrain
        old_dir = Path(sr.model["folder"])
        old = dict(zip(AGENTS, load_pair(old_dir, window=app.window, kind=app.predictor.kind)))
        fit, episodes, experience = run_rounds(app, old, old_dir, sr.run_dir / "rounds",
                                               log_metrics=lambda m, step: sr.tracker.log_metrics(m, step=step))  # fmt: skip
        metrics = fit.metrics
        for agent, pred in old.items():
            metrics.update(evaluate_agent(pred, fit.val_frame, app.window, agent, prefix="before_"))
        # a new folder (name-2, name-3... if taken): never the model a finished run used;
        # `retrain.replace` (the DVC pipeline's own output): swapped in whole at that name
        meta = {"retrained_from": portable_path(old_dir), "experience_files": len(experience), "rounds": rt.rounds}
        new_dir = save_artifacts(fit.predictors, sr.targets["retrain.artifact"], meta, metrics, exclusive=not rt.replace)
        log_pair(sr, new_dir)
        sr.tracker.log_params({"model.retrained_pair_id": pair_id_of(fit.predictors)})
        save_figures(sr, fit, tag="_retrained")
        if rt.eval_episodes > 0:
            log.info("retrained pair -> %s; evaluating before/after on %d episodes", new_dir, rt.eval_episodes)
        metrics.update(success_before_after(app, old_dir, new_dir, rt.eval_episodes, before_pair_id=sr.model["pair_id"]))
        metrics.update(error_changes(metrics))
        metrics.update(
            {
                "eval_episodes": rt.eval_episodes,
                "experience_files": len(experience),
                "rounds": rt.rounds,
                "merged_episodes": episodes,
                "artifact_before": str(old_dir),
                "artifact_after": str(new_dir),
            }
        )
        return sr.finish(metrics)


def _summary(m: dict) -> str:
    return (
        f"retrained ({m['rounds']} rounds) on {m['merged_episodes']} episodes -> {m['artifact_after']}; "
        f"CAV 1-step RMSE {m['before_cav_pos_rmse_1step_m']:.4f} -> {m['after_cav_pos_rmse_1step_m']:.4f} m, "
        f"HDV {m['before_hdv_pos_rmse_1step_m']:.4f} -> {m['after_hdv_pos_rmse_1step_m']:.4f} m; "
        + (f"success {m['success_rate_before']:.0%} -> {m['success_rate_after']:.0%} on the same {m['eval_episodes']} seeds"
           if m["eval_episodes"] else "success not measured (retrain.eval_episodes=0)")
    )


main = main_of("retrain", run, _summary)

if __name__ == "__main__":
    main()
