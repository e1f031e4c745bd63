"""The three state-prediction networks of the paper, behind one registry.

Each maps a normalised window (B, w, F) to a normalised next-state delta (B, 6). They never
see raw units: `pipeline.predictors.predictor.Predictor` owns the normalisation.
"""

from __future__ import annotations

import torch
from torch import nn

N_OUT = 6


class LinReg(nn.Module):
    """Linear regression: one linear layer over the flattened window."""

    def __init__(self, window: int, in_features: int, hidden: int = 0):
        super().__init__()
        self.linear = nn.Linear(window * in_features, N_OUT)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear(x.flatten(1))


class FCN(nn.Module):
    """Three fully connected layers with ReLU over the flattened window."""

    def __init__(self, window: int, in_features: int, hidden: int = 64):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(window * in_features, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, N_OUT),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x.flatten(1))


class LSTM(nn.Module):
    """One LSTM layer over the window; a linear head on its last output."""

    def __init__(self, window: int, in_features: int, hidden: int = 64):
        super().__init__()
        self.lstm = nn.LSTM(in_features, hidden, num_layers=1, batch_first=True)
        self.head = nn.Linear(hidden, N_OUT)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out, _ = self.lstm(x)
        return self.head(out[:, -1])


MODELS: dict[str, type[nn.Module]] = {"linreg": LinReg, "fcn": FCN, "lstm": LSTM}


def build_model(kind: str, window: int, in_features: int, hidden: int) -> nn.Module:
    try:
        cls = MODELS[kind]
    except KeyError:
        raise ValueError(f"unknown predictor kind {kind!r}; known: {sorted(MODELS)}") from None
    return cls(window, in_features, hidden)
