"""retrain: refit the predictors on warm-up + planning experience and measure the change.

    python -m stages.retrain [retrain.from_scratch=false] [retrain.eval_episodes=20]

Merges the warm-up buffer with every experience buffer plan_eval wrote under
`paths.experience_dir` (Algorithm 1, last line), retrains f_CAV and f_HDV (from the previous
weights, or from scratch), saves them in a new folder beside the old ones (`retrain.artifact`,
with a numeric suffix if it exists: never the model a finished run used) and re-evaluates both
models: prediction error on the same validation episodes, and plan_eval success on the same seeds.
"""

from __future__ import annotations

import logging
import copy
import dataclasses
from pathlib import Path

from omegaconf import DictConfig

from pipeline.config import AppConfig, portable_path
from pipeline.data.buffer import BufferFileError, check_buffer_file, read_buffers
from pipeline.predictors.artifact import load_pair, read_manifest
from pipeline.predictors.source import describe_models
from pipeline.stage import main_of, stage_run
from pipeline.evaluation import evaluate
from pipeline.training import AGENTS, evaluate_agent, fit_agents, log_pair, save_artifacts, save_figures


log = logging.getLogger(__name__)

def experience_files(app: AppConfig) -> list[Path]:
    files = sorted(Path(app.paths.experience_dir).glob("*.parquet"))
    if not files:
        raise BufferFileError(f"{app.paths.experience_dir}: no experience buffers (they are written by the `plan_eval` stage)")
    return files


def _inputs(app: AppConfig) -> None:
    check_buffer_file(app.paths.warmup_buffer, made_by="warmup_collect", min_episodes=2)
    for path in experience_files(app):
        check_buffer_file(path, made_by="plan_eval")


def _outputs(app: AppConfig) -> list[tuple[str, Path]]:
    return [("retrain.artifact", Path(app.retrain.artifact).parent)]


def _model(app: AppConfig) -> dict:
    return describe_models(app.predictor, app.paths, app.tracking, app.window)


def run(cfg: DictConfig) -> dict:
    with stage_run(cfg, inputs=_inputs, outputs=_outputs, model=_model) as sr:
        app = sr.cfg
        experience = experience_files(app)
        old_dir = Path(sr.model["folder"])
        old = dict(zip(AGENTS, load_pair(old_dir, window=app.window, kind=app.predictor.kind)))
        merged = read_buffers([Path(app.paths.warmup_buffer), *experience])
        rt = app.retrain
        init = None if rt.from_scratch else {agent: copy.deepcopy(pred) for agent, pred in old.items()}
        preds, histories, metrics, val_windows, val_frame = fit_agents(
            sr,
            merged,
            init=init,
            metric_prefix="after_",
            epochs=None if rt.from_scratch else rt.epochs,
            lr=None if rt.from_scratch else rt.lr,
        )
        for agent, pred in old.items():
            metrics.update(evaluate_agent(pred, val_frame, app.window, agent, prefix="before_"))
        # a new folder (name-2, name-3... if taken): never the model a finished run used
        meta = {"retrained_from": portable_path(old_dir), "experience_files": len(experience)}
        new_dir = save_artifacts(preds, Path(rt.artifact), meta, metrics, exclusive=True)
        log_pair(sr, new_dir)
        sr.tracker.log_params({"model.retrained_pair_id": read_manifest(new_dir)["pair_id"]})
        save_figures(sr, preds, histories, val_windows, tag="_retrained")

        success = {"success_rate_before": None, "success_rate_after": None, "success_rate_change": None}
        if rt.eval_episodes > 0:  # 0: the caller measures success itself (benchmarks/retraining.py)
            eval_cfg = dataclasses.replace(app, episodes=rt.eval_episodes)
            log.info("retrained pair -> %s; evaluating before/after on %d episodes", new_dir, rt.eval_episodes)
            before, _, _ = evaluate(eval_cfg, models_dir=str(old_dir))
            after, _, _ = evaluate(eval_cfg, models_dir=str(new_dir))
            success = {
                "success_rate_before": before["success_rate"],
                "success_rate_after": after["success_rate"],
                "success_rate_change": after["success_rate"] - before["success_rate"],
            }
        metrics.update(
            {
                **success,
                "eval_episodes": rt.eval_episodes,
                "experience_files": len(experience),
                "merged_episodes": int(merged["episode"].nunique()),
                "artifact_before": str(old_dir),
                "artifact_after": str(new_dir),
            }
        )
        for key in ("cav_pos_rmse_1step_m", "hdv_pos_rmse_1step_m", "cav_pos_err_10step_m", "hdv_pos_err_10step_m"):
            before_value, after_value = metrics[f"before_{key}"], metrics[f"after_{key}"]
            metrics[f"change_{key}"] = None if before_value is None or after_value is None else after_value - before_value
        return sr.finish(metrics)


def _summary(m: dict) -> str:
    return (
        f"retrained on {m['merged_episodes']} episodes -> {m['artifact_after']}; "
        f"CAV 1-step RMSE {m['before_cav_pos_rmse_1step_m']:.4f} -> {m['after_cav_pos_rmse_1step_m']:.4f} m, "
        f"HDV {m['before_hdv_pos_rmse_1step_m']:.4f} -> {m['after_hdv_pos_rmse_1step_m']:.4f} m; "
        + (f"success {m['success_rate_before']:.0%} -> {m['success_rate_after']:.0%} on the same {m['eval_episodes']} seeds"
           if m["eval_episodes"] else "success not measured (retrain.eval_episodes=0)")
    )


main = main_of("retrain", run, _summary)

if __name__ == "__main__":
    main()
