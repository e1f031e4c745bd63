"""The paper's Figure 5 from a sweep's MLflow runs: success rate against n and h per speed."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from pipeline.reporting.figures import save_figure  # noqa: E402
from pipeline.reporting.paper import DECISION_MS, SUCCESS_RANGES  # noqa: E402

CELL_KEYS = ["speed", "n", "h"]


def runs_table(runs: pd.DataFrame) -> pd.DataFrame:
    """MLflow `search_runs` frame -> one row per job: speed, n, h, planner, predictor, family,
    success_rate, episodes, decision_ms_p50 (params come back as strings)."""
    need = ["params.speed", "params.n", "params.h", "metrics.success_rate"]
    missing = [c for c in need if c not in runs.columns]
    if missing:
        raise ValueError(f"the runs lack {missing}: not a plan_eval sweep?")
    out = pd.DataFrame(
        {
            "speed": runs["params.speed"].astype(float),
            "n": runs["params.n"].astype(int),
            "h": runs["params.h"].astype(int),
            "planner": runs.get("params.planner", pd.Series(["?"] * len(runs))).astype(str),
            "predictor": runs.get("params.predictor", pd.Series(["?"] * len(runs))).astype(str),
            "family": runs.get("params.family", pd.Series(["?"] * len(runs))).astype(str),
            "success_rate": runs["metrics.success_rate"].astype(float),
            "episodes": runs.get("metrics.episodes", pd.Series([np.nan] * len(runs))).astype(float),
            "decision_ms_p50": runs.get("metrics.decision_ms_p50", pd.Series([np.nan] * len(runs))).astype(float),
        }
    )
    return out.sort_values(CELL_KEYS, kind="stable").reset_index(drop=True)


def heatmaps(table: pd.DataFrame, path: Path) -> Path:
    speeds = sorted(table["speed"].unique())
    fig, axes = plt.subplots(1, len(speeds), figsize=(4.2 * len(speeds), 3.6), squeeze=False)
    for ax, speed in zip(axes[0], speeds):
        grid = table[table["speed"] == speed].pivot_table(index="n", columns="h", values="success_rate", aggfunc="mean")
        im = ax.imshow(grid.to_numpy(), vmin=0, vmax=1, cmap="RdYlGn", origin="lower", aspect="auto")
        ax.set_xticks(range(len(grid.columns)), [str(c) for c in grid.columns])
        ax.set_yticks(range(len(grid.index)), [str(i) for i in grid.index])
        for (i, j), v in np.ndenumerate(grid.to_numpy()):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=8)
        ax.set_title(f"{speed:g} m/s")
        ax.set_xlabel("planning horizon h [steps]")
        ax.set_ylabel("trajectories n")
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8, label="success rate")
    return save_figure(fig, path, tight=False, bbox_inches="tight")


def lines(table: pd.DataFrame, path: Path) -> Path:
    speeds = sorted(table["speed"].unique())
    fig, axes = plt.subplots(1, len(speeds), figsize=(4.2 * len(speeds), 3.4), squeeze=False, sharey=True)
    for ax, speed in zip(axes[0], speeds):
        sub = table[table["speed"] == speed]
        for n, g in sub.groupby("n"):
            g = g.groupby("h")["success_rate"].mean()
            ax.plot(g.index, g.values, marker="o", label=f"n={n}")
        for (s, h), (lo, hi) in SUCCESS_RANGES.items():
            if s == speed:
                ax.vlines(h, lo - 0.015, hi + 0.015, colors="k", linewidth=4, alpha=0.35)  # visible even if lo == hi
        ax.set_title(f"{speed:g} m/s (grey bars: the authors' results)")
        ax.set_xlabel("planning horizon h [steps]")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("success rate")
    axes[0, -1].legend()
    return save_figure(fig, path)


def markdown(table: pd.DataFrame) -> str:
    parts = []
    for speed, sub in table.groupby("speed"):
        grid = sub.pivot_table(index="n", columns="h", values="success_rate", aggfunc="mean")
        head = "| n \\ h | " + " | ".join(str(h) for h in grid.columns) + " |"
        rows = [f"| {n} | " + " | ".join(f"{v:.2f}" for v in grid.loc[n]) + " |" for n in grid.index]
        parts.append(f"**{speed:g} m/s**\n\n{head}\n|---|" + "---|" * len(grid.columns) + "\n" + "\n".join(rows))
    ref = ["| speed | h | ours (min-max over n) | authors (over n) |", "|---|---|---|---|"]
    for (speed, h), (lo, hi) in sorted(SUCCESS_RANGES.items()):
        sub = table[(table["speed"] == speed) & (table["h"] == h)]
        ours = f"{sub['success_rate'].min():.2f}-{sub['success_rate'].max():.2f}" if len(sub) else "not run"
        ref.append(f"| {speed} | {h} | {ours} | {lo:.2f}-{hi:.2f} |")
    lat = ["| n | h | ours p50 (ms) | authors (ms) |", "|---|---|---|---|"]
    for (n, h), ms in sorted(DECISION_MS.items()):
        sub = table[(table["n"] == n) & (table["h"] == h)]
        ours = f"{sub['decision_ms_p50'].median():.2f}" if len(sub) else "not run"
        lat.append(f"| {n} | {h} | {ours} | {ms} |")
    return (
        "\n\n".join(parts)
        + "\n\nAgainst the authors' results (their success ignored road-side collisions):\n\n"
        + "\n".join(ref)
        + "\n\nDecision time:\n\n"
        + "\n".join(lat)
        + "\n"
    )
