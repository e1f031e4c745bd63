"""Prediction error in physical units: 1-step position RMSE and open-loop H-step drift; and the
calibration of an ensemble's predicted spread."""

from __future__ import annotations

import numpy as np
import torch

from pipeline.data.windows import Windows
from pipeline.predictors.ensemble import EnsemblePredictor
from pipeline.predictors.predictor import Predictor


def position_rmse_1step_m(pred: Predictor, w: Windows) -> float:
    """RMSE [m] of the predicted next position (Euclidean) over the samples."""
    p = pred.predict(w.states, w.controls)
    return float(np.sqrt(np.mean(np.sum((p[:, :2] - w.target[:, :2]) ** 2, axis=1))))


def rollout_position_error_m(pred: Predictor, w: Windows) -> float:
    """Mean Euclidean position error [m] at the last step of an open-loop rollout over the
    samples' horizon (predictions fed back into the window; true commands for the CAV)."""
    horizon = w.targets.shape[1]
    if pred.uses_controls:
        traj = pred.rollout(w.states, w.controls[:, :-1], w.future_controls)
    else:
        traj = pred.rollout(w.states, horizon=horizon)
    return float(np.mean(np.linalg.norm(traj[:, -1, :2] - w.targets[:, -1, :2], axis=1)))


def has_spread(pred: Predictor) -> bool:
    """Whether the predictor predicts a spread to calibrate: a probabilistic ensemble, or a
    deterministic one of at least two members (their spread is the sigma)."""
    return isinstance(pred, EnsemblePredictor) and (pred.probabilistic or pred.members >= 2)


def calibration(pred: EnsemblePredictor, w: Windows) -> dict[str, float]:
    """How well the predicted spread covers the 1-step targets, per feature in the normalised
    delta space (each feature's band maps affinely to physical units, so coverage is unit-free):
    `coverage_1sigma` and `coverage_2sigma` are the fractions of target values within 1 and 2
    predicted sigma of the predicted mean (a calibrated Gaussian: 0.683 and 0.954), `nll` the
    mean Gaussian negative log-likelihood per feature value [nats]. The Gaussian is the
    ensemble's moment-matched one (`EnsemblePredictor.predictive`)."""
    mean, var = pred.predictive(w.states, w.controls)
    with torch.no_grad():
        y = pred.normalised_targets(torch.as_tensor(w.states), torch.as_tensor(w.target)).numpy()
    var = np.maximum(var, 1e-12)  # a feature on which all members agree exactly
    dist = np.abs(y - mean) / np.sqrt(var)
    nll = 0.5 * (np.log(2 * np.pi * var) + (y - mean) ** 2 / var)
    return {"coverage_1sigma": float(np.mean(dist <= 1.0)), "coverage_2sigma": float(np.mean(dist <= 2.0)), "nll": float(np.mean(nll))}
