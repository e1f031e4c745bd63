"""Training loops: a `Predictor` by MSE on normalised next-state deltas (eq. 2), Adam; an
`EnsemblePredictor` member by member on bootstraps (MSE, or Gaussian NLL for probabilistic
members).

With `loss_steps` K > 1 the loss is that of the model's own open-loop rollout: from each window
the network predicts K steps, each fed back into the window as the planner does (the CAV on its
recorded commands), and every step's prediction is scored against the recorded state, in the
units of the one-step loss (the error of X[t+k] divided by the one-step delta's scale), averaged
over the steps that exist. Gradients run through the fed-back states, so the network learns to
keep the errors of its own rollouts small rather than only its next step's: the planner scores
plans by h-step rollouts, where one-step errors compound. K = 1 is the one-step loss.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from pipeline.data.windows import Windows
from pipeline.predictors.ensemble import EnsemblePredictor, GaussianHead, LOGVAR_BOUND_WEIGHT
from pipeline.predictors.predictor import Predictor


@dataclass
class History:
    """Per-epoch mean squared error in normalised units (scale-free, comparable across models)."""

    train_loss: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)


def _tensors(pred: Predictor, w: Windows) -> tuple[torch.Tensor, torch.Tensor]:
    s = torch.as_tensor(w.states)
    c = None if w.controls is None else torch.as_tensor(w.controls)
    x = pred.normalised_inputs(s, c)
    y = pred.normalised_targets(s, torch.as_tensor(w.target)).float()
    return x, y


@torch.no_grad()
def normalised_mse(pred: Predictor, w: Windows) -> float:
    x, y = _tensors(pred, w)
    return float(torch.mean((pred.net(x) - y) ** 2))


def _elementwise(member, out, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A member's output on a batch -> (its mean prediction, the loss per element): the squared
    error of a deterministic network; for a Gaussian head the NLL up to constants."""
    if not isinstance(member, GaussianHead):
        return out, (out - y) ** 2
    mean, logvar = out
    return mean, 0.5 * ((mean - y) ** 2 * torch.exp(-logvar) + logvar)


def _bound_penalty(member) -> torch.Tensor | float:
    """mbrl-lib's small penalty keeping a Gaussian head's log-variance bounds tight (0 otherwise)."""
    if not isinstance(member, GaussianHead):
        return 0.0
    return LOGVAR_BOUND_WEIGHT * (member.max_logvar.sum() - member.min_logvar.sum())


def member_loss(member, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """MSE of a deterministic network; for a Gaussian head the NLL (up to constants, per element)
    plus the log-variance bounds' penalty."""
    _, elementwise = _elementwise(member, member(x), y)
    return torch.mean(elementwise) + _bound_penalty(member)


@dataclass
class RolloutBatch:
    """The training windows as tensors for the rollout loss: histories, commands, K targets."""

    states: torch.Tensor  # (N, w, 6) float64
    controls: torch.Tensor | None  # (N, w, 3) C[t-w+1..t]
    future_controls: torch.Tensor | None  # (N, K, 3) C[t..t+K-1]
    targets: torch.Tensor  # (N, K, 6) X[t+1..t+K]
    valid: torch.Tensor  # (N, K) float32, 1 where the target exists

    @classmethod
    def of(cls, w: Windows, steps: int) -> "RolloutBatch":
        if w.targets.shape[1] < steps:
            raise ValueError(f"the rollout loss over {steps} steps needs windows with {steps} targets, got {w.targets.shape[1]}")
        valid = np.ones((len(w), steps), dtype=bool) if w.valid is None else w.valid[:, :steps]
        return cls(
            torch.as_tensor(w.states),
            None if w.controls is None else torch.as_tensor(w.controls),
            None if w.future_controls is None else torch.as_tensor(w.future_controls[:, :steps]),
            torch.as_tensor(w.targets[:, :steps]),
            torch.as_tensor(valid, dtype=torch.float32),
        )


def rollout_loss(pred: Predictor, member, batch: RolloutBatch, idx: torch.Tensor) -> torch.Tensor:
    """The mean over existing targets of the K-step open-loop rollout's loss (`member_loss`'s
    per-element MSE or NLL at each step; the window is fed the member's mean)."""
    s = batch.states[idx]
    c = None if batch.controls is None else batch.controls[idx]
    valid = batch.valid[idx]
    steps = batch.targets.shape[1]
    total = torch.zeros(())
    for k in range(steps):
        y = pred.normalised_targets(s, batch.targets[idx, k]).float()
        mean, elementwise = _elementwise(member, member(pred.normalised_inputs(s, c)), y)
        total = total + (elementwise.mean(dim=1) * valid[:, k]).sum()
        if k + 1 < steps:
            nxt = s[:, -1] + mean.double() * pred.out_std + pred.out_mean
            s = torch.cat([s[:, 1:], nxt[:, None]], dim=1)
            if c is not None:
                c = torch.cat([c[:, 1:], batch.future_controls[idx, k + 1 : k + 2]], dim=1)
    return total / valid.sum() + _bound_penalty(member)


def _batch_loss(pred: Predictor, train: Windows, loss_steps: int) -> Callable[[nn.Module, torch.Tensor], torch.Tensor]:
    """`loss(member, idx)` on the training windows `idx`: the one-step loss, or the K-step
    rollout loss (the tensors each needs built once, here)."""
    if loss_steps == 1:
        x, y = _tensors(pred, train)
        return lambda member, idx: member_loss(member, x[idx], y[idx])
    batch = RolloutBatch.of(train, loss_steps)
    return lambda member, idx: rollout_loss(pred, member, batch, idx)


def _members_and_samples(pred: Predictor, n: int, generator: torch.Generator) -> tuple[list, list]:
    """The networks to fit and the windows each is fitted on: an ensemble's members each on its
    own bootstrap (n windows drawn with replacement); a plain network on every window (None)."""
    if isinstance(pred, EnsemblePredictor):
        members = list(pred.net.members)
        return members, [torch.randint(0, n, (n,), generator=generator) for _ in members]
    return [pred.net], [None]


def train_predictor(
    pred: Predictor,
    train: Windows,
    val: Windows,
    *,
    epochs: int,
    batch_size: int,
    lr: float,
    weight_decay: float = 0.0,
    generator: torch.Generator,
    refit_normaliser: bool = True,
    loss_steps: int = 1,
    on_epoch: Callable[[int, float, float], None] | None = None,
    progress: bool | None = None,
    desc: str = "train",
) -> History:
    """Fit `pred` on `train`, evaluating on `val` after every epoch.

    A plain predictor's network is fitted on every training window; an `EnsemblePredictor`'s
    members each on their own bootstrap of them (N windows drawn with replacement by
    `generator`), in lockstep: each epoch is one pass of every member, each with its own Adam
    and cosine schedule, and one normalisation (fitted on all of `train`) serves all members.
    The history is the (expectation's) normalised MSE. `refit_normaliser=False` keeps the
    normalisation of an already trained predictor (for fine-tuning from previous weights).
    `loss_steps` > 1 trains on the rollout loss (`rollout_loss`; `train` needs that many
    targets a window, e.g. `build_windows(..., horizon=loss_steps, partial=True)`).
    `progress=None` shows a bar only on a terminal.
    """
    if len(train) == 0 or len(val) == 0:
        raise ValueError(f"empty training ({len(train)}) or validation ({len(val)}) set")
    if refit_normaliser:
        pred.fit_normaliser(train.states, train.controls, train.target)
    loss_of = _batch_loss(pred, train, loss_steps)
    members, samples = _members_and_samples(pred, len(train), generator)
    opts = [torch.optim.Adam(m.parameters(), lr=lr, weight_decay=weight_decay) for m in members]
    scheds = [torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs) for opt in opts]
    history = History()
    bar = tqdm(range(epochs), desc=desc, disable=(not progress) if progress is not None else None, leave=False)
    for epoch in bar:
        pred.net.train()
        for member, sample, opt, sched in zip(members, samples, opts, scheds):
            order = torch.randperm(len(train) if sample is None else len(sample), generator=generator)
            perm = order if sample is None else sample[order]
            for start in range(0, len(perm), batch_size):
                idx = perm[start : start + batch_size]
                loss = loss_of(member, idx)
                opt.zero_grad()
                loss.backward()
                opt.step()
            sched.step()
        pred.net.eval()
        history.train_loss.append(normalised_mse(pred, train))
        history.val_loss.append(normalised_mse(pred, val))
        bar.set_postfix(train=f"{history.train_loss[-1]:.2e}", val=f"{history.val_loss[-1]:.2e}")
        if on_epoch is not None:
            on_epoch(epoch, history.train_loss[-1], history.val_loss[-1])
    return history


