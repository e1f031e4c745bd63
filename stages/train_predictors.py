"""train_predictors: fit f_CAV(X, A) and f_HDV(X) on transition buffers (Algorithm 1, #2).

    python -m stages.train_predictors [predictor=linreg|fcn|lstm] [window=5] [seed=0]

Reads the warm-up buffer, splits by episode, trains the configured predictor for the CAV
and the HDVs (one HDV model applied to each HDV), saves `cav.pt` and `hdv.pt` under
`predictor.artifact`, and writes the loss curves (paper Figure 3) and prediction examples
(Figure 4) in the run directory.
"""

from __future__ import annotations

from pathlib import Path

import hydra
import numpy as np
import pandas as pd
import torch
from omegaconf import DictConfig

from pipeline.config import AppConfig
from pipeline.data.buffer import read_buffer
from pipeline.data.windows import Windows, build_windows, split_by_episode
from pipeline.predictors.artifact import save_predictor
from pipeline.predictors.evaluate import position_rmse_1step_m, rollout_position_error_m
from pipeline.predictors.predictor import Predictor
from pipeline.predictors.trainer import History, normalised_mse, train_predictor
from pipeline.reporting.plots import prediction_examples, training_curves
from pipeline.stage import StageRun, stage_run

AGENTS = ("cav", "hdv")
ROLLOUT_STEPS = 10


def fit_agents(
    sr: StageRun,
    frame: pd.DataFrame,
    *,
    init: dict[str, Predictor] | None = None,
    metric_prefix: str = "",
    epochs: int | None = None,
    lr: float | None = None,
) -> tuple[dict[str, Predictor], dict[str, History], dict, dict[str, Windows], pd.DataFrame]:
    """Train one predictor per agent on `frame` (split by episode); `init` continues from
    given predictors (their normalisation kept); `epochs`/`lr` override the predictor config.
    Returns predictors, histories, metrics, validation windows and the validation rows."""
    app: AppConfig = sr.cfg
    p = app.predictor
    rng = np.random.default_rng(app.seed)
    torch_gen = torch.Generator().manual_seed(app.seed)
    torch.manual_seed(app.seed)
    samples = {agent: build_windows(frame, app.window, agent) for agent in AGENTS}
    train_eps, val_eps = split_by_episode(samples["cav"], p.val_fraction, rng)
    preds, histories, metrics, val_windows = {}, {}, {}, {}
    val_frame = frame[frame["episode"].isin(val_eps)]
    for agent in AGENTS:
        w = samples[agent]
        train, val = w.subset(np.isin(w.episode, train_eps)), w.subset(np.isin(w.episode, val_eps))
        pred = init[agent] if init else Predictor(p.kind, agent, app.window, p.hidden)

        def log_epoch(epoch, tr, va, agent=agent):
            sr.tracker.log_metrics({f"{metric_prefix}{agent}_train_loss": tr, f"{metric_prefix}{agent}_val_loss": va}, step=epoch)

        histories[agent] = train_predictor(
            pred,
            train,
            val,
            epochs=epochs or p.epochs,
            batch_size=p.batch_size,
            lr=lr or p.lr,
            weight_decay=p.weight_decay,
            generator=torch_gen,
            refit_normaliser=init is None,
            on_epoch=log_epoch,
            desc=f"{p.kind} {agent}",
        )
        pred.eval()
        metrics.update(evaluate_agent(pred, val_frame, app.window, agent, prefix=metric_prefix))
        metrics[f"{metric_prefix}{agent}_train_samples"] = len(train)
        metrics[f"{metric_prefix}{agent}_val_samples"] = len(val)
        preds[agent], val_windows[agent] = pred, val
    return preds, histories, metrics, val_windows, val_frame


def evaluate_agent(pred: Predictor, frame: pd.DataFrame, window: int, agent: str, prefix: str = "") -> dict:
    """Validation metrics of one agent's predictor on the episodes in `frame`."""
    one = build_windows(frame, window, agent)
    ten = build_windows(frame, window, agent, horizon=ROLLOUT_STEPS)
    return {
        f"{prefix}{agent}_val_mse": normalised_mse(pred, one),
        f"{prefix}{agent}_pos_rmse_1step_m": position_rmse_1step_m(pred, one),
        f"{prefix}{agent}_pos_err_{ROLLOUT_STEPS}step_m": rollout_position_error_m(pred, ten) if len(ten) else float("nan"),
    }


def save_figures(sr: StageRun, preds, histories, val_windows, tag: str = "") -> None:
    rng = np.random.default_rng(sr.cfg.seed)
    curves = training_curves({a: histories[a] for a in ("hdv", "cav")}, sr.run_dir / f"training_curves{tag}.png", title=f"({sr.cfg.predictor.kind})")
    examples = prediction_examples(preds, val_windows, sr.run_dir / f"prediction_examples{tag}.png", rng)
    for path in (curves, examples):
        sr.tracker.log_artifact(path, "figures")


def save_artifacts(preds: dict[str, Predictor], folder: Path, meta: dict) -> dict[str, Path]:
    return {agent: save_predictor(pred, folder / f"{agent}.pt", meta={**meta, "agent": agent}) for agent, pred in preds.items()}


def run(cfg: DictConfig) -> dict:
    with stage_run(cfg) as sr:
        app = sr.cfg
        frame = read_buffer(app.paths.warmup_buffer, made_by="warmup_collect")
        preds, histories, metrics, val_windows, _ = fit_agents(sr, frame)
        folder = Path(app.predictor.artifact)
        paths = save_artifacts(preds, folder, {"buffer": app.paths.warmup_buffer, "seed": app.seed})
        for path in paths.values():
            sr.tracker.log_artifact(path, "model")
        save_figures(sr, preds, histories, val_windows)
        metrics.update({"predictor": app.predictor.kind, "artifact": str(folder), "mlflow_run_id": sr.tracker.run_id or ""})
        return sr.finish(metrics)


@hydra.main(version_base="1.3", config_path="../conf", config_name="train_predictors")
def main(cfg: DictConfig) -> None:
    m = run(cfg)
    print(
        f"{m['predictor']}: CAV 1-step RMSE {m['cav_pos_rmse_1step_m']:.4f} m, HDV {m['hdv_pos_rmse_1step_m']:.4f} m; "
        f"10-step drift CAV {m['cav_pos_err_10step_m']:.3f} m, HDV {m['hdv_pos_err_10step_m']:.3f} m -> {m['artifact']}"
    )


if __name__ == "__main__":
    main()
