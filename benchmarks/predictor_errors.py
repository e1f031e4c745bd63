"""Where a pair's predictions drift: the open-loop position error per vehicle role and horizon.

    python -m benchmarks.predictor_errors --pairs NAME=DIR [NAME=DIR ...] --buffers PATH [PATH ...]
                                          [--horizons 1 10 20 40] [--page NAME [--results-dir docs/results] [--command TEXT]]

`--pairs`: published predictor pairs (train_predictors or retrain), each read with the window its
manifest records. `--buffers`: transition buffers (`*.parquet` files, or folders searched
recursively), best episodes none of the pairs learned from, e.g. a plan_eval run's experience.

For every sample with a window behind it and H recorded steps ahead, each pair predicts H steps
open loop (its predictions fed back into its window; the CAV fed the commands it recorded), and
the table gives the mean Euclidean error [m] of the predicted position H steps ahead, for the CAV
and for each HDV role (`at_fault`, `lead`, `follower`, `traffic`) apart. The training stages'
validation errors pool every HDV, most of them background drivers keeping their lane; the at-fault
HDV's error is the one the planner escapes from.

The errors are against the recorded states. With sensor noise (the hard preset) an HDV's recorded
state is its noisy observation, so every HDV figure includes its target's noise (about
sqrt(2) x `sensor_noise_pos_m` at any horizon); the CAV's own state is recorded exactly.
`--page NAME` publishes the table and a figure of error against horizon as docs/results/NAME.md.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import pandas as pd

from pipeline.data.buffer import read_buffers
from pipeline.data.windows import build_windows
from pipeline.errors import UserError
from pipeline.predictors.artifact import load_pair, manifest_window
from pipeline.predictors.evaluate import rollout_position_error_m
from pipeline.reporting.results import RESULTS_DIR, module_command, named_folders, page_name, write_results_page
from pipeline.sim.env import DT_S
from pipeline.sim.vehicles import ROLES, TRAFFIC

AGENTS = ("cav", *ROLES[1:], TRAFFIC)  # the CAV, then the HDV roles in the env's order
HORIZONS = (1, 10, 20, 40)  # simulator steps


class PredictorErrorsError(UserError):
    """An input that cannot be measured (named in the message)."""


def buffer_files(paths: list[Path]) -> list[Path]:
    """The buffer files named, folders searched recursively, in order; a path that is neither is refused."""
    files = []
    for path in paths:
        if path.is_dir():
            found = sorted(path.rglob("*.parquet"))
            if not found:
                raise PredictorErrorsError(f"{path}: no transition buffers (*.parquet) in this folder")
            files += found
        elif path.is_file():
            files.append(path)
        else:
            raise PredictorErrorsError(f"{path}: no such buffer file or folder")
    return files


def role_errors(f_cav, f_hdv, frame: pd.DataFrame, window: int, horizons) -> dict[tuple[str, int], tuple[float | None, int]]:
    """(agent, H) -> (mean position error [m] H steps ahead, samples) of one pair on `frame`,
    for the CAV and each HDV role present; (None, 0) where no sample has H steps ahead."""
    out = {}
    for agent in AGENTS:
        rows = frame if agent == "cav" else frame[frame["role"] == agent]
        if agent != "cav" and rows.empty:
            continue
        for horizon in horizons:
            w = build_windows(rows, window, "cav" if agent == "cav" else "hdv", horizon=horizon)
            pred = f_cav if agent == "cav" else f_hdv
            out[agent, horizon] = (rollout_position_error_m(pred, w), len(w)) if len(w) else (None, 0)
    return out


def _steps(horizon: int) -> str:
    return f"{horizon} ({horizon * DT_S:g} s)"


def table(results: dict[str, dict], horizons) -> list[str]:
    """Markdown: one row per pair and agent, one column per horizon, and the samples."""
    lines = ["| pair | vehicle | " + " | ".join(f"{_steps(h)} [m]" for h in horizons) + " | samples (1 step) |",
             "|---|---|" + "---|" * (len(horizons) + 1)]  # fmt: skip
    for name, errors in results.items():
        for agent in AGENTS:
            if (agent, horizons[0]) not in errors:
                continue
            cells = [f"{e:.3f}" if e is not None else "-" for e, _ in (errors[agent, h] for h in horizons)]
            lines.append(f"| {name} | {agent} | " + " | ".join(cells) + f" | {errors[agent, horizons[0]][1]} |")
    return lines


def figure(results: dict[str, dict], horizons, path: Path) -> Path:
    """Error against horizon, one panel per vehicle, one line per pair."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agents = [a for a in AGENTS if any((a, horizons[0]) in e for e in results.values())]
    fig, axes = plt.subplots(1, len(agents), figsize=(3.2 * len(agents), 3.0), sharey=False, squeeze=False)
    for ax, agent in zip(axes[0], agents):
        for name, errors in results.items():
            points = [(h * DT_S, errors[agent, h][0]) for h in horizons if (agent, h) in errors and errors[agent, h][0] is not None]
            if points:
                ax.plot(*zip(*points), marker="o", label=name)
        ax.set_title(agent)
        ax.set_xlabel("horizon [s]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("mean position error [m]")
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", nargs="+", required=True, metavar="NAME=DIR", help="published predictor pairs")
    parser.add_argument("--buffers", nargs="+", type=Path, required=True, help="buffer files, or folders of them (*.parquet, recursively)")
    parser.add_argument("--horizons", nargs="+", type=int, default=list(HORIZONS), help="simulator steps ahead (default: 1 10 20 40)")
    parser.add_argument("--page", type=page_name, help="publish as docs/results/PAGE.md")
    parser.add_argument("--results-dir", type=Path, default=RESULTS_DIR)
    parser.add_argument("--command", help="the command the page names (default: this one); for scripts that call it")
    args = parser.parse_args(argv)
    if any(h < 1 for h in args.horizons):
        parser.error(f"--horizons: steps ahead must be positive, got {args.horizons}")
    horizons = sorted(set(args.horizons))
    named = named_folders(parser, "--pairs", args.pairs)
    try:
        pairs = {}
        for name, folder in named.items():  # every pair loaded and checked before any work
            window = manifest_window(folder)
            pairs[name] = (*load_pair(folder, window=window), window)
        files = buffer_files(args.buffers)
        frame = read_buffers(files, made_by="plan_eval")
    except UserError as e:  # ArtifactError, BufferFileError: named
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
    results = {name: role_errors(f_cav, f_hdv, frame, window, horizons) for name, (f_cav, f_hdv, window) in pairs.items()}
    lines = table(results, horizons)
    print("\n".join(lines))
    if args.page:
        windows = ", ".join(f"{name}: {w}" for name, (_, _, w) in pairs.items())
        episodes = int(frame["episode"].nunique())
        body = "\n".join([
            f"Open-loop position error of each pair's prediction H simulator steps ahead ({DT_S:g} s a step), "
            f"per vehicle, on {episodes} episodes from {len(files)} buffers; history windows {windows}. "
            "Against the recorded states: with sensor noise every HDV figure includes its target's noise.",
            "", *lines, "", f"![error against horizon]({args.page}.png)",
        ])  # fmt: skip
        with tempfile.TemporaryDirectory() as tmp:
            png = figure(results, horizons, Path(tmp) / "errors.png")
            path = write_results_page(args.page, "Prediction errors by vehicle role", body,
                                      command=args.command or module_command("benchmarks.predictor_errors", argv),
                                      episodes=f"{episodes} episodes", folder=args.results_dir, figures={f"{args.page}.png": png})  # fmt: skip
        print(f"-> {path}")


if __name__ == "__main__":
    main()
