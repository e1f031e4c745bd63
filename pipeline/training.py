"""Fitting the state predictors f_CAV(X, A) and f_HDV(X) (Algorithm 1, #2): training per agent
with an episode-wise validation split, validation metrics, figures, and publishing the pair
(files, manifest, registered MLflow Model). Used by the train_predictors and retrain stages."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from pipeline.config import PredictorConfig
from pipeline.errors import NonFiniteError
from pipeline.data.windows import Windows, build_windows, split_by_episode
from pipeline.predictors.artifact import MANIFEST, save_pair
from pipeline.predictors.ensemble import new_predictor
from pipeline.predictors.evaluate import calibration, has_spread, position_rmse_1step_m, rollout_position_error_m
from pipeline.predictors.mlflow_model import log_pair_model, registered_name
from pipeline.predictors.predictor import Predictor
from pipeline.predictors.trainer import History, normalised_mse, train_predictor
from pipeline.reporting.plots import prediction_examples, training_curves
from pipeline.stage import StageRun, non_finite_metrics

log = logging.getLogger(__name__)

AGENTS = ("cav", "hdv")
ROLLOUT_STEPS = 10
ERROR_KEYS = ("cav_pos_rmse_1step_m", "hdv_pos_rmse_1step_m", "cav_pos_err_10step_m", "hdv_pos_err_10step_m")


@dataclass
class FitResult:
    """A fitted pair: one predictor per agent, its training history, its validation metrics,
    and the validation windows (per agent) and rows it was measured on."""

    predictors: dict[str, Predictor]
    histories: dict[str, History]
    metrics: dict
    val_windows: dict[str, Windows]
    val_frame: pd.DataFrame


def fit_agents(
    p: PredictorConfig,
    frame: pd.DataFrame,
    *,
    window: int,
    seed: int,
    init: dict[str, Predictor] | None = None,
    metric_prefix: str = "",
    epochs: int | None = None,
    lr: float | None = None,
    log_metrics: Callable[[dict, int], None] | None = None,
) -> FitResult:
    """Train one predictor per agent on `frame` (split by episode, `seed`); `init` continues from
    given predictors (their normalisation kept); `epochs`/`lr` override the predictor config.
    `log_metrics(metrics, epoch)` receives each epoch's losses (`<prefix><agent>_train_loss`, ...)."""
    # one thread: networks this small gain nothing from more, and the weights then do not depend
    # on the machine's core count (the same inputs give the same pair, and the same dvc.lock)
    torch.set_num_threads(1)
    rng = np.random.default_rng(seed)
    torch_gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    # every step with a successor is a sample; the rollout loss's later targets where they exist
    samples = {agent: build_windows(frame, window, agent, horizon=p.loss_steps, partial=True) for agent in AGENTS}
    train_eps, val_eps = split_by_episode(samples["cav"], p.val_fraction, rng)
    result = FitResult({}, {}, {}, {}, frame[frame["episode"].isin(val_eps)])
    for agent in AGENTS:
        w = samples[agent]
        train, val = w.subset(np.isin(w.episode, train_eps)), w.subset(np.isin(w.episode, val_eps))
        pred = init[agent] if init else new_predictor(p, agent, window)

        def log_epoch(epoch, tr, va, agent=agent):
            if log_metrics is not None:
                log_metrics({f"{metric_prefix}{agent}_train_loss": tr, f"{metric_prefix}{agent}_val_loss": va}, epoch)

        result.histories[agent] = train_predictor(
            pred, train, val, epochs=epochs or p.epochs, batch_size=p.batch_size, lr=lr or p.lr, weight_decay=p.weight_decay,
            generator=torch_gen, refit_normaliser=init is None, loss_steps=p.loss_steps, on_epoch=log_epoch, desc=f"{p.kind} {agent}",
        )  # fmt: skip
        pred.eval()
        result.metrics.update(evaluate_agent(pred, result.val_frame, window, agent, prefix=metric_prefix))
        result.metrics[f"{metric_prefix}{agent}_train_samples"] = len(train)
        result.metrics[f"{metric_prefix}{agent}_val_samples"] = len(val)
        result.predictors[agent], result.val_windows[agent] = pred, val
    return result


def error_changes(metrics: dict) -> dict:
    """`change_<key>` = after - before for each prediction error the retrain stage compares
    (None where either is missing)."""
    out = {}
    for key in ERROR_KEYS:
        before, after = metrics[f"before_{key}"], metrics[f"after_{key}"]
        out[f"change_{key}"] = None if before is None or after is None else after - before
    return out


def evaluate_agent(pred: Predictor, frame: pd.DataFrame, window: int, agent: str, prefix: str = "") -> dict:
    """Validation metrics of one agent's predictor on the episodes in `frame`; an ensemble's
    also its calibration (`<agent>_val_coverage_1sigma`, `_2sigma`, `<agent>_val_nll`)."""
    one = build_windows(frame, window, agent)
    ten = build_windows(frame, window, agent, horizon=ROLLOUT_STEPS)
    metrics = {
        f"{prefix}{agent}_val_mse": normalised_mse(pred, one),
        f"{prefix}{agent}_pos_rmse_1step_m": position_rmse_1step_m(pred, one),
        # None: no validation episode is long enough for a 10-step rollout
        f"{prefix}{agent}_pos_err_{ROLLOUT_STEPS}step_m": rollout_position_error_m(pred, ten) if len(ten) else None,
    }
    if has_spread(pred):
        metrics.update({f"{prefix}{agent}_val_{k}": v for k, v in calibration(pred, one).items()})
    return metrics


def save_figures(sr: StageRun, fit: FitResult, tag: str = "") -> None:
    rng = np.random.default_rng(sr.cfg.seed)
    curves = training_curves({a: fit.histories[a] for a in ("hdv", "cav")}, sr.run_dir / f"training_curves{tag}.png", title=f"({sr.cfg.predictor.kind})")
    examples = prediction_examples(fit.predictors, fit.val_windows, sr.run_dir / f"prediction_examples{tag}.png", rng)
    for path in (curves, examples):
        sr.tracker.log_artifact(path, "figures")


def save_artifacts(preds: dict[str, Predictor], folder: Path, meta: dict, metrics: dict, *, exclusive: bool = False) -> Path:
    """Publish the pair (one folder, one step); refused if a metric is not finite (the model
    did not train to numbers). Returns the folder written."""
    bad = non_finite_metrics(metrics)
    if bad:
        raise NonFiniteError(f"{folder}: not published, non-finite (NaN or inf) validation metrics {bad}")
    return save_pair(preds, folder, meta, exclusive=exclusive)


def log_pair(sr: StageRun, folder: Path) -> str | None:
    """Log the pair's files (`model/`) and the pair as a registered MLflow Model
    (`crash-avoidance-<kind>`, a new version); returns the version (None if not tracked)."""
    for name in ("cav.pt", "hdv.pt", MANIFEST):
        sr.tracker.log_artifact(folder / name, "model")
    version = log_pair_model(sr.tracker, folder, sr.cfg.predictor.kind)
    if version:
        log.info("registered %s version %s (load: models:/%s/%s)", registered_name(sr.cfg.predictor.kind), version,
                 registered_name(sr.cfg.predictor.kind), version)  # fmt: skip
    return version
