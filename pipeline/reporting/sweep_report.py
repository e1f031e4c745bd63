"""The paper's Figure 5 from a sweep's MLflow runs: success rate against n and h per speed."""

from __future__ import annotations

import logging
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from matplotlib.patches import Rectangle  # noqa: E402

from pipeline.errors import UserError  # noqa: E402
from pipeline.tracking import SWEEP_TAG  # noqa: E402
from pipeline.reporting.figures import save_figure  # noqa: E402
from pipeline.reporting.paper import DECISION_MS, SUCCESS_RANGES  # noqa: E402
from pipeline.stats import wilson_interval  # noqa: E402

log = logging.getLogger(__name__)

CELL_KEYS = ["speed", "n", "h"]


GRID_KEYS = {"speed", "n", "h"}
BASE_VARIANT_KEYS = ["planner", "predictor", "family"]  # always in the table; split on when they vary
PARAM_OF_KEY = {"scenario": "family", "scenario.family": "family"}  # override key -> the child's param


def swept_keys(parents: pd.DataFrame) -> list[str]:
    """The child-run params a sweep varied besides speed, n and h, from the parent's params
    (the grid: values with a comma, or an optuna search space)."""
    keys = []
    for col in parents.columns:
        if col.startswith("params.") and parents[col].astype(str).str.contains(r",|\(").any():
            key = PARAM_OF_KEY.get(col.removeprefix("params."), col.removeprefix("params."))
            if key not in GRID_KEYS and key not in keys:
                keys.append(key)
    return keys


def failed_jobs(parents: pd.DataFrame, job_runs: pd.DataFrame, finished: pd.DataFrame) -> int:
    """Jobs that failed or never ran: the parent's count (it knows the grid, and the jobs that
    failed before opening a run), else the unfinished child runs."""
    if "tags.jobs_failed" in parents and parents["tags.jobs_failed"].notna().any():
        return int(parents["tags.jobs_failed"].dropna().astype(int).sum())
    return len(job_runs) - len(finished)


def runs_table(runs: pd.DataFrame, extra_keys: list[str] | None = None) -> pd.DataFrame:
    """MLflow `search_runs` frame -> one row per job: speed, n, h, planner, predictor, family,
    the other swept `extra_keys`, success_rate, episodes, decision_ms_p50 (params come back as
    strings)."""
    need = ["params.speed", "params.n", "params.h", "metrics.success_rate"]
    missing = [c for c in need if c not in runs.columns]
    if missing:
        raise ValueError(f"the runs lack {missing}: not a plan_eval sweep?")
    columns = {
        "speed": runs["params.speed"].astype(float),
        "n": runs["params.n"].astype(int),
        "h": runs["params.h"].astype(int),
        **{k: runs.get(f"params.{k}", pd.Series(["?"] * len(runs), index=runs.index)).astype(str) for k in BASE_VARIANT_KEYS},
        **{k: runs.get(f"params.{k}", pd.Series(["?"] * len(runs), index=runs.index)).astype(str)
           for k in (extra_keys or []) if k not in BASE_VARIANT_KEYS},  # fmt: skip
        "success_rate": runs["metrics.success_rate"].astype(float),
        "episodes": runs.get("metrics.episodes", pd.Series([np.nan] * len(runs), index=runs.index)).astype(float),
        "decision_ms_p50": runs.get("metrics.decision_ms_p50", pd.Series([np.nan] * len(runs), index=runs.index)).astype(float),
    }
    out = pd.DataFrame(columns)
    low, high = _intervals(runs, out)
    out["ci_low"], out["ci_high"] = low, high
    return out.sort_values(CELL_KEYS, kind="stable").reset_index(drop=True)


def _intervals(runs: pd.DataFrame, table: pd.DataFrame) -> tuple[list[float], list[float]]:
    """Each run's Wilson 95% interval: logged by plan_eval (`success_ci_low/high`), or computed
    from its success rate and episodes for runs logged before it was (NaN if neither)."""
    low, high = [], []
    for i in range(len(table)):
        row = runs.iloc[i]
        lo, hi = row.get("metrics.success_ci_low", np.nan), row.get("metrics.success_ci_high", np.nan)
        if pd.isna(lo) or pd.isna(hi):
            n = table["episodes"].iloc[i]
            lo, hi = wilson_interval(int(round(table["success_rate"].iloc[i] * n)), int(n)) if n > 0 else (np.nan, np.nan)
        low.append(float(lo))
        high.append(float(hi))
    return low, high


VALUE_COLUMNS = ("success_rate", "episodes", "decision_ms_p50", "ci_low", "ci_high")


def variants(table: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """(label, rows) per combination of the non-grid keys that vary in the sweep, e.g.
    `predictor=fcn family=cut_in`; one ("", table) when only speed, n and h vary. Cells are
    never averaged across predictors, planners or families."""
    keys = [c for c in table.columns if c not in (*CELL_KEYS, *VALUE_COLUMNS)]
    varying = [k for k in keys if table[k].nunique() > 1]
    if not varying:
        return [("", table)]
    return [(" ".join(f"{k}={v}" for k, v in zip(varying, key if isinstance(key, tuple) else (key,))), g)
            for key, g in table.groupby(varying, sort=True)]  # fmt: skip


def _panel_title(label: str, speed: float, suffix: str = "") -> str:
    return f"{label}\n{speed:g} m/s{suffix}" if label else f"{speed:g} m/s{suffix}"


def heatmaps(table: pd.DataFrame, path: Path) -> Path:
    speeds = sorted(table["speed"].unique())
    groups = variants(table)
    fig, axes = plt.subplots(len(groups), len(speeds), figsize=(4.2 * len(speeds), 3.6 * len(groups)), squeeze=False)
    for row, (label, sub_table) in enumerate(groups):
        for ax, speed in zip(axes[row], speeds):
            sub = sub_table[sub_table["speed"] == speed]
            grid = sub.pivot_table(index="n", columns="h", values="success_rate", aggfunc="mean")
            im = ax.imshow(grid.to_numpy(), vmin=0, vmax=1, cmap="RdYlGn", origin="lower", aspect="auto")
            ax.set_xticks(range(len(grid.columns)), [str(c) for c in grid.columns])
            ax.set_yticks(range(len(grid.index)), [str(i) for i in grid.index])
            for (i, j), v in np.ndenumerate(grid.to_numpy()):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=8)
            _hatch_indistinguishable(ax, sub, grid)
            ax.set_title(_panel_title(label, speed))
            ax.set_xlabel("planning horizon h [steps]")
        axes[row][0].set_ylabel("trajectories n")  # once a row: the panels sit close
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8, label="success rate")
    fig.text(0.45, -0.01, "hatched: the cell's Wilson 95% interval overlaps the best cell's of its panel",
             ha="center", va="top", fontsize=9)  # once for the figure: a panel is too narrow for it  # fmt: skip
    return save_figure(fig, path, tight=False, bbox_inches="tight")


def _hatch_indistinguishable(ax, sub: pd.DataFrame, grid: pd.DataFrame) -> None:
    """Hatch the cells whose Wilson 95% interval overlaps the best cell's: the data cannot tell
    them from the best."""
    if sub.empty or sub["ci_low"].isna().all():
        return
    lows = sub.pivot_table(index="n", columns="h", values="ci_low", aggfunc="mean")
    highs = sub.pivot_table(index="n", columns="h", values="ci_high", aggfunc="mean")
    values = grid.to_numpy()
    bi, bj = np.unravel_index(np.nanargmax(values), values.shape)
    best_low = lows.to_numpy()[bi, bj]
    for (i, j), high in np.ndenumerate(highs.to_numpy()):
        if (i, j) != (bi, bj) and np.isfinite(high) and high >= best_low:
            ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="//", edgecolor="k", linewidth=0, alpha=0.5))


def lines(table: pd.DataFrame, path: Path) -> Path:
    speeds = sorted(table["speed"].unique())
    horizons = sorted(table["h"].unique())
    groups = variants(table)
    fig, axes = plt.subplots(len(groups), len(speeds), figsize=(4.2 * len(speeds), 3.4 * len(groups)), squeeze=False, sharey=True)
    for row, (label, sub_table) in enumerate(groups):
        for ax, speed in zip(axes[row], speeds):
            sub = sub_table[sub_table["speed"] == speed]
            for n, g in sub.groupby("n"):
                g = g.groupby("h")[["success_rate", "ci_low", "ci_high"]].mean()
                err = np.clip(np.vstack([g["success_rate"] - g["ci_low"], g["ci_high"] - g["success_rate"]]), 0.0, None)
                ax.errorbar(g.index, g["success_rate"], yerr=np.nan_to_num(err), marker="o", capsize=2, label=f"n={n}")
            for (s, h), (lo, hi) in SUCCESS_RANGES.items():
                if s == speed:
                    ax.vlines(h, lo - 0.015, hi + 0.015, colors="k", linewidth=4, alpha=0.35)  # visible even if lo == hi
            ax.set_title(_panel_title(label, speed, " (error bars: Wilson 95%; grey: the authors)"))
            ax.set_xticks(horizons)  # the swept h, not matplotlib's own ticks
            ax.set_xlabel("planning horizon h [steps]")
            ax.set_ylim(-0.02, 1.02)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
        axes[row, 0].set_ylabel("success rate")
    return save_figure(fig, path)


def _grids(table: pd.DataFrame) -> list[str]:
    parts = []
    for speed, sub in table.groupby("speed"):
        grid = sub.pivot_table(index="n", columns="h", values="success_rate", aggfunc="mean")
        head = "| n \\ h | " + " | ".join(str(h) for h in grid.columns) + " |"
        rows = [f"| {n} | " + " | ".join(f"{v:.2f}" for v in grid.loc[n]) + " |" for n in grid.index]
        parts.append(f"**{speed:g} m/s**\n\n{head}\n|---|" + "---|" * len(grid.columns) + "\n" + "\n".join(rows))
    return parts


def markdown(table: pd.DataFrame) -> str:
    parts = []
    for label, sub in variants(table):
        if label:
            parts.append(f"### {label}")
        parts += _grids(sub)
    pooled = " (min-max over n and over every variant above)" if len(variants(table)) > 1 else " (min-max over n)"
    ref = [f"| speed | h | ours{pooled} | authors (over n) |", "|---|---|---|---|"]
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


class ReportError(UserError, RuntimeError):
    pass


def _runs(tracker, exp):
    """(all runs frame, finished child runs frame) of one sweep experiment."""
    import mlflow

    mlflow.set_tracking_uri(tracker.uri)
    runs = mlflow.search_runs(experiment_ids=[exp.experiment_id])
    if "tags.mlflow.parentRunId" not in runs:
        return runs, runs.iloc[:0]
    runs = newest_sweep(runs, exp.name)
    children = runs[runs["tags.mlflow.parentRunId"].notna()]
    return runs, children[children["status"] == "FINISHED"]


def newest_sweep(runs: pd.DataFrame, name: str) -> pd.DataFrame:
    """The runs of the newest sweep of each folder in an experiment: a later sweep into the same
    folder (a rerun by `dvc repro`) lands in the same experiment, and its jobs replace the
    earlier ones. Sweeps of other folders sharing the experiment (tracking.sweep_experiment) stay."""
    parents = runs[runs["tags.mlflow.parentRunId"].isna()]
    folder = parents[f"tags.{SWEEP_TAG}"] if f"tags.{SWEEP_TAG}" in parents else pd.Series("", index=parents.index)
    newest = parents.assign(_folder=folder.fillna("")).sort_values("start_time").groupby("_folder").tail(1)
    if len(newest) == len(parents):
        return runs
    log.warning("report: %s holds %d sweeps of %d folder(s); reporting the newest of each", name, len(parents), len(newest))
    keep = set(newest["run_id"])
    return runs[runs["run_id"].isin(keep) | runs["tags.mlflow.parentRunId"].isin(keep)]


def find_sweep(tracker, name: str | None):
    """(experiment, runs, finished children) of the sweep called `name`; else of the newest
    sweep with finished jobs (saying which newer ones it skipped)."""
    client = tracker.client()
    if name:
        exp = client.get_experiment_by_name(name)
        if exp is None:
            raise ReportError(f"report.experiment: no MLflow experiment named {name!r}")
        runs, children = _runs(tracker, exp)
        if children.empty:
            raise ReportError(f"report.experiment: sweep {name!r} has no finished job runs ({len(runs)} runs in all)")
        return exp, runs, children
    sweeps = sorted((e for e in client.search_experiments() if "-sweep/" in e.name), key=lambda e: e.creation_time or 0, reverse=True)
    if not sweeps:
        raise ReportError("report.experiment: no sweep experiment in the tracking store; run a multirun first")
    for skipped, exp in enumerate(sweeps):
        runs, children = _runs(tracker, exp)
        if not children.empty:
            if skipped:
                log.warning("report: the %d newest sweep(s) have no finished jobs (newest: %s); reporting %s", skipped, sweeps[0].name, exp.name)
            return exp, runs, children
    raise ReportError(f"report.experiment: none of the {len(sweeps)} sweep experiments has a finished job run")
