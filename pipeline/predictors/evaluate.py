"""Prediction error in physical units: 1-step position RMSE and open-loop H-step drift."""

from __future__ import annotations

import numpy as np

from pipeline.data.windows import Windows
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
