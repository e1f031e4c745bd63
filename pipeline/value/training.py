"""Learning the value from buffers: targets, an episode-wise split, the ensemble's training and
its honesty on the held-out episodes (used by the train_value stage)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
from scipy.stats import spearmanr

from pipeline.data.windows import split_by_episode
from pipeline.planning.objective import Objective
from pipeline.sim.actions import N_ACTIONS
from pipeline.value.model import ValueModel, train_fitted_q, train_value
from pipeline.value.targets import Targets, buffer_targets


@dataclass
class ValueFit:
    model: ValueModel
    losses: list[float]
    metrics: dict
    val: Targets


def rank_correlation(a: np.ndarray, b: np.ndarray) -> float | None:
    """Spearman's rho; None where it is undefined (fewer than 2 rows, or either side constant)."""
    if len(a) < 2 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return None
    return float(spearmanr(a, b).statistic)


def honesty(model: ValueModel, held_out: Targets) -> dict:
    """How the predicted remaining cost ranks against the realised one on held-out rows:
    Spearman's rho of the whole value and of its step-cost part, and the crash head's Brier score
    (for a Q: the heads of the action taken in each row, which the realised cost followed)."""
    predicted, spread = model.predict(held_out.features)
    realised = held_out.remaining(model.crash_cost)
    with torch.no_grad():
        out = model.heads(torch.as_tensor(held_out.features, dtype=torch.float32))
        if model.actions > 1:
            out = out[:, torch.arange(len(realised)), torch.as_tensor(held_out.action, dtype=torch.long)]
        heads = out.double().mean(0)
    crash_p = torch.sigmoid(heads[:, 1]).numpy()
    return {
        "val_spearman_rho": rank_correlation(predicted, realised),
        "val_step_cost_spearman_rho": rank_correlation(heads[:, 0].numpy(), held_out.step_cost),
        "val_crash_brier": float(np.mean((crash_p - held_out.crash) ** 2)),
        "val_value_spread_median": float(np.median(spread)),
        "val_rows": int(len(realised)),
        "val_episodes": int(len(np.unique(held_out.episode))),
    }


def fit_value(frame: pd.DataFrame, objective: Objective, scenario, v, *, seed: int) -> ValueFit:
    """The value (`value` config `v`) fitted on the episodes of `frame` but a held-out share,
    with the planner's `objective` defining the step cost; metrics measured on the held-out ones."""
    torch.set_num_threads(1)  # small networks; and the weights then do not depend on the core count
    torch.manual_seed(seed)
    targets = buffer_targets(frame, objective, scenario, gamma=v.discount, vehicles=v.vehicles)
    train_eps, val_eps = split_by_episode(targets, v.val_fraction, np.random.default_rng(seed))
    train, val = targets.subset(np.isin(targets.episode, train_eps)), targets.subset(np.isin(targets.episode, val_eps))
    generator = torch.Generator().manual_seed(seed)
    if v.kind == "fitted_q":
        model = ValueModel(v.vehicles, v.hidden, v.members, v.crash_cost, v.discount, actions=N_ACTIONS)
        losses = train_fitted_q(model, train, iterations=v.iterations, epochs=v.epochs, batch_size=v.batch_size, lr=v.lr,
                                weight_decay=v.weight_decay, generator=generator)  # fmt: skip
    else:
        model = ValueModel(v.vehicles, v.hidden, v.members, v.crash_cost, v.discount)
        losses = train_value(model, train, epochs=v.epochs, batch_size=v.batch_size, lr=v.lr, weight_decay=v.weight_decay, generator=generator)
    metrics = {
        **honesty(model, val),
        "train_rows": int(len(train.episode)),
        "train_episodes": int(len(train_eps)),
        "train_crash_share": float(np.mean(train.crash > 0)),
        "final_train_loss": losses[-1],
    }
    return ValueFit(model, losses, metrics, val)
