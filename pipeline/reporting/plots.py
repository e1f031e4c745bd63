"""Matplotlib figures (Agg backend, PNG). Each function writes one file and returns its path."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.data.windows import Windows  # noqa: E402
from pipeline.predictors.predictor import Predictor  # noqa: E402
from pipeline.reporting.figures import save_figure  # noqa: E402


def training_curves(histories: dict, path: Path, title: str = "") -> Path:
    """The paper's Figure 3: train/validation loss per epoch, one panel per agent.

    histories: {"hdv": History, "cav": History}.
    """
    fig, axes = plt.subplots(1, len(histories), figsize=(5 * len(histories), 3.6), squeeze=False)
    for ax, (agent, hist) in zip(axes[0], histories.items()):
        epochs = np.arange(1, len(hist.train_loss) + 1)
        ax.semilogy(epochs, hist.train_loss, label="train")
        ax.semilogy(epochs, hist.val_loss, label="validation")
        ax.set_title(f"{agent.upper()} state prediction {title}".strip())
        ax.set_xlabel("epoch")
        ax.set_ylabel("MSE (normalised next-state delta)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    return save_figure(fig, path)


def prediction_examples(preds: dict, windows: dict, path: Path, rng: np.random.Generator, k: int = 5) -> Path:
    """The paper's Figure 4: for k random validation samples per agent, the input window
    (dashed), the true next location (dot) and the predicted one (star), x and y against
    the step, positions relative to the window's last position."""
    agents = list(preds)
    fig, axes = plt.subplots(len(agents), 2, figsize=(10, 3.4 * len(agents)), squeeze=False)
    for row, agent in enumerate(agents):
        pred: Predictor = preds[agent]
        w: Windows = windows[agent]
        idx = rng.choice(len(w), size=min(k, len(w)), replace=False)
        p = pred.predict(w.states[idx], None if w.controls is None else w.controls[idx])
        steps = np.arange(-w.states.shape[1] + 1, 1)
        for col, (dim, name) in enumerate(((0, "x"), (1, "y"))):
            ax = axes[row, col]
            for j, i in enumerate(idx):
                ref = w.states[i, -1, dim]
                colour = f"C{j}"
                ax.plot(steps, w.states[i, :, dim] - ref, "--", color=colour, alpha=0.8)
                ax.plot([1], [w.target[i, dim] - ref], "o", color=colour)
                ax.plot([1], [p[j, dim] - ref], "*", color=colour, markersize=12, markerfacecolor="none")
            ax.set_title(f"{agent.upper()}: {name} (dash: input, dot: truth, star: prediction)")
            ax.set_xlabel("step (0 = now)")
            ax.set_ylabel(f"{name} - {name}_t [m]")
            ax.grid(True, alpha=0.3)
    return save_figure(fig, path)
