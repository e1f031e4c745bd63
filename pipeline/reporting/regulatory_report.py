"""The regulatory report's figure and tables, from judged cells (`pipeline.regulatory`)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from pipeline.criticality import MEASURES  # noqa: E402
from pipeline.regulatory import matrix  # noqa: E402
from pipeline.reporting.figures import save_figure  # noqa: E402


def _label(value) -> str:
    return f"{value:g}" if isinstance(value, (int, float, np.floating)) else str(value)


def matrices_figure(judged: pd.DataFrame, road: str, configurations: list[str], main_axes: dict[str, tuple[str, str]], path: Path) -> Path:
    """One panel per family (rows) and configuration (columns): the share of cells avoided over
    the family's two main axes (green all, red none), each entry `avoided/cells`, a black frame
    where the configuration lost a cell the C&C model avoids."""
    families = [f for f in main_axes if f in set(judged.loc[judged["road"] == road, "family"])]
    fig, axes = plt.subplots(len(families), len(configurations), figsize=(3.3 * len(configurations), 2.9 * len(families)), squeeze=False)
    for i, family in enumerate(families):
        rows_axis, cols_axis = main_axes[family]
        for j, configuration in enumerate(configurations):
            ax = axes[i][j]
            m = matrix(judged, road, family, configuration, main_axes[family])
            if m.empty:
                ax.set_axis_off()
                continue
            rows, cols = sorted(m[rows_axis].unique()), sorted(m[cols_axis].unique())
            share = np.full((len(rows), len(cols)), np.nan)
            for r in m.itertuples(index=False):
                y, x = rows.index(getattr(r, rows_axis)), cols.index(getattr(r, cols_axis))
                share[y, x] = r.avoided / r.cells
                ax.text(x, y, f"{r.avoided}/{r.cells}", ha="center", va="center", fontsize=7)
                if r.failures:
                    ax.add_patch(plt.Rectangle((x - 0.5, y - 0.5), 1, 1, fill=False, lw=2.0, ec="black"))
            ax.imshow(share, vmin=0, vmax=1, cmap="RdYlGn", origin="lower", aspect="auto")
            ax.set_xticks(range(len(cols)), [_label(c) for c in cols], fontsize=7)
            ax.set_yticks(range(len(rows)), [_label(r) for r in rows], fontsize=7)
            ax.set_xlabel(cols_axis, fontsize=7)
            ax.set_ylabel(rows_axis, fontsize=7)
            ax.set_title(f"{family}\n{configuration}", fontsize=8)
    fig.suptitle(f"Cells avoided, {road} road (framed: a cell the C&C model avoids, lost)", fontsize=9)
    return save_figure(fig, path)


def _md_table(frame: pd.DataFrame) -> str:
    cols = list(frame.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(_label(v) for v in row) + " |")
    return "\n".join(lines)


def summary_markdown(table: pd.DataFrame) -> str:
    view = table.rename(columns={"preventable": "C&C avoids", "failures": "lost vs C&C", "extra": "beyond C&C",
                                 "must_avoid": "must avoid", "must_avoid_collisions": "must-avoid collisions"})  # fmt: skip
    return _md_table(view)


def matrix_markdown(judged: pd.DataFrame, road: str, family: str, configurations: list[str], axes: tuple[str, str]) -> str:
    """Rows: the first main axis; one column per (second axis value): `avoided/cells` per
    configuration, `!` after an entry with a cell lost against the C&C model."""
    parts = []
    for configuration in configurations:
        m = matrix(judged, road, family, configuration, axes)
        if m.empty:
            continue
        m["entry"] = [f"{a}/{c}{'!' if f else ''}" for a, c, f in zip(m["avoided"], m["cells"], m["failures"])]
        pivot = m.pivot(index=axes[0], columns=axes[1], values="entry").fillna("-")
        pivot.columns = [f"{axes[1]}={_label(c)}" for c in pivot.columns]
        pivot = pivot.reset_index()
        parts.append(f"`{configuration}`\n\n" + _md_table(pivot))
    return "\n\n".join(parts)


def criticality_markdown(judged: pd.DataFrame, road: str, configurations: list[str]) -> str:
    """Per configuration: the median over cells of each episode-level measure (where finite), and
    how many cells passed the point of no return for braking / steering (TTB, TTS = -inf)."""
    rows = []
    for configuration in configurations:
        sub = judged[(judged["road"] == road) & (judged["configuration"] == configuration)]
        if sub.empty:
            continue
        row = {"configuration": configuration, "cells": len(sub)}
        for name in (m for m in MEASURES if m in sub):
            values = pd.to_numeric(sub[name], errors="coerce").to_numpy(dtype=float)
            finite = values[np.isfinite(values)]
            row[name] = f"{np.median(finite):.2f}" if len(finite) else "-"
        for name in (m for m in ("ttb_min_s", "tts_min_s") if m in sub):
            values = pd.to_numeric(sub[name], errors="coerce").to_numpy(dtype=float)
            row[f"{name} = -inf"] = int(np.sum(values == -math.inf))
        rows.append(row)
    return _md_table(pd.DataFrame(rows)) if rows else ""


def checks_markdown(checks: list[dict]) -> str:
    if not checks:
        return "(no target applies)"
    frame = pd.DataFrame(checks)
    frame["met"] = frame["met"].map(lambda m: "met" if m else "MISSED")
    return _md_table(frame[["road", "scope", "what", "measured", "met"]])
