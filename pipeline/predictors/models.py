"""The three state-prediction networks of the paper.

Each maps a normalised window (B, w, F) to a normalised next-state delta (B, 6). They never
see raw units: `pipeline.predictors.predictor.Predictor` owns the normalisation. Each is built
from the `predictor.net` node (`conf/predictor/<kind>.yaml`, `_target_` + its own arguments;
`window`, `in_features` and `out_features` are given at run time). A new network is a module
with an `nn.Module` of this shape plus one YAML file; `LINEAR_CHAIN = True` (flatten, then
Linear and ReLU layers only) lets the planner run it as plain numpy matrix products. A network
that takes `out_features` (6 by default) can also be the trunk of an ensemble member's Gaussian
head (`predictor.probabilistic=true`: 12 outputs, the mean and log-variance of the delta).
"""

from __future__ import annotations

import torch
from torch import nn

from typing import Annotated

from pipeline.checks import POSITIVE, at_most, checked

MAX_HIDDEN = 8192
Hidden = Annotated[int, POSITIVE, at_most(MAX_HIDDEN, f"{MAX_HIDDEN} units (a wider layer does not fit a CPU run)")]

N_OUT = 6


class LinReg(nn.Module):
    """Linear regression: one linear layer over the flattened window."""

    LINEAR_CHAIN = True

    def __init__(self, window: int, in_features: int, out_features: int = N_OUT):
        super().__init__()
        self.linear = nn.Linear(window * in_features, out_features)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear(x.flatten(1))


@checked
class FCN(nn.Module):
    """Three fully connected layers with ReLU over the flattened window."""

    LINEAR_CHAIN = True

    def __init__(self, window: int, in_features: int, hidden: Hidden, out_features: int = N_OUT):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(window * in_features, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, out_features),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x.flatten(1))


@checked
class LSTM(nn.Module):
    """One LSTM layer over the window; a linear head on its last output."""

    def __init__(self, window: int, in_features: int, hidden: Hidden, out_features: int = N_OUT):
        super().__init__()
        self.lstm = nn.LSTM(in_features, hidden, num_layers=1, batch_first=True)
        self.head = nn.Linear(hidden, out_features)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out, _ = self.lstm(x)
        return self.head(out[:, -1])

