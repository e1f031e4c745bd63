"""train_predictors: fit f_CAV(X, A) and f_HDV(X) on transition buffers (Algorithm 1, #2).

    python -m stages.train_predictors [predictor=linreg|fcn|lstm] [window=5] [seed=0]

Reads the warm-up buffer, splits by episode, trains the configured predictor for the CAV
and the HDVs (one HDV model applied to each HDV), saves `cav.pt` and `hdv.pt` under
`predictor.artifact`, and writes the loss curves (paper Figure 3) and prediction examples
(Figure 4) in the run directory.
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from pipeline.config import AppConfig, portable_path
from pipeline.data.buffer import check_buffer_file, read_buffer
from pipeline.io import target_parent
from pipeline.predictors.artifact import pair_id_of
from pipeline.stage import main_of, stage_run
from pipeline.training import AGENTS, fit_agents, log_pair, save_artifacts, save_figures

log = logging.getLogger(__name__)


def _inputs(app: AppConfig) -> None:
    check_buffer_file(app.paths.warmup_buffer, made_by="warmup_collect", min_episodes=2)


def _outputs(app: AppConfig) -> list[tuple[str, Path]]:
    return [("predictor.artifact", target_parent("predictor.artifact", app.predictor.artifact, folder=True))]


def run(cfg: DictConfig) -> dict:
    with stage_run(cfg, inputs=_inputs, outputs=_outputs, publishes=["predictor.artifact"]) as sr:
        app = sr.cfg
        frame = read_buffer(app.paths.warmup_buffer, made_by="warmup_collect")
        fit = fit_agents(app.predictor, frame, window=app.window, seed=app.seed, log_metrics=lambda m, epoch: sr.tracker.log_metrics(m, step=epoch))
        metrics = fit.metrics
        meta = {"buffer": portable_path(app.paths.warmup_buffer), "seed": app.seed}
        folder = save_artifacts(fit.predictors, sr.targets["predictor.artifact"], meta, metrics)
        log.info("model pair -> %s", folder)
        log_pair(sr, folder)
        sr.tracker.log_params({"model.pair_id": pair_id_of(fit.predictors)})  # the pair published; runs that use it log it too
        save_figures(sr, fit)
        metrics.update({"predictor": app.predictor.kind, "artifact": str(folder), "mlflow_run_id": sr.tracker.run_id or ""})
        return sr.finish(metrics)


def _summary(m: dict) -> str:
    drift = " ".join(f"{a.upper()} {m[f'{a}_pos_err_10step_m']:.3f} m" for a in AGENTS if m[f"{a}_pos_err_10step_m"] is not None)
    return (
        f"{m['predictor']}: CAV 1-step RMSE {m['cav_pos_rmse_1step_m']:.4f} m, HDV {m['hdv_pos_rmse_1step_m']:.4f} m; "
        f"10-step drift {drift or 'n/a'} -> {m['artifact']}"
    )


main = main_of("train_predictors", run, _summary)

if __name__ == "__main__":
    main()
