"""Decision times of planner configurations, every decision timed in several runs of the same episodes.

    python -m benchmarks.decision_time --rows default= value="+planner/terminal_value=learned" \
        [--repeats 3] [--reference default] [--target-ms 20] [--page NAME] [--command TEXT] \
        -- [plan_eval overrides common to every row, e.g. +experiment=[hard] speed=25 seed=6 episodes=300]

A row is a name and its plan_eval overrides (one string, split like a shell line; empty: the
common overrides alone; the common ones follow `--`, which ends the rows). Each repeat drives every row on the same episodes, one row after the
other and in one process (plan_eval's `jobs=1`: a vehicle runs one planner), so the rows of a
repeat share the machine's state. The planners are deterministic: the repeats of a row make the
same decisions, which is checked (the CAV's actions and the outcomes of every episode).

Why several runs: on a shared virtual machine a decision's wall time is its own work plus
whatever the host takes from the core while it runs. That second part comes in bursts that
follow neither the scene nor the planner, so the slowest 1% of one run's decisions are mostly
not the slowest 1% of another run of the same decisions. Interruptions only add time, so each
decision's least time over the repeats is the planner's own (timeit's minimum of repeats, per
decision); its p50 and p99 are reported beside those of each run (host included), and the ratio
of each row's p99 to the reference row's, measured in the same repeats.

Prints one line per row and run, then the table and the target (`--target-ms`) for both
readings; `--page NAME` publishes the table and a figure (the share of decisions slower than t)
as docs/results/NAME.md (`--results-dir` elsewhere).
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import UserError
from pipeline.reporting.results import RESULTS_DIR, module_command, page_name, write_results_page


class DecisionTimeError(UserError, RuntimeError):
    """The benchmark cannot measure what it was asked: a row that makes no timed decisions, or
    repeats of a row that did not make the same decisions."""


@dataclass
class Row:
    """One configuration: its overrides, then each repeat's decision times [ms] and the facts
    the repeats must agree on."""

    name: str
    overrides: list[str]
    runs: list[np.ndarray] = field(default_factory=list)
    busy_cores: list[float | None] = field(default_factory=list)
    actions: np.ndarray | None = None
    outcomes: list[bool] | None = None
    evaluations: float | None = None

    def least(self) -> np.ndarray:
        """Each decision's least time over the repeats."""
        return np.min(np.stack(self.runs), axis=0)


def parse_rows(parser: argparse.ArgumentParser, items: list[str]) -> list[Row]:
    """`NAME=OVERRIDES` arguments -> rows, in order; a malformed or repeated name is a usage error."""
    rows: list[Row] = []
    for item in items:
        name, sep, overrides = item.partition("=")
        if not sep or not name:
            parser.error(f"--rows: expected NAME=OVERRIDES (OVERRIDES may be empty), got {item!r}")
        if name in (r.name for r in rows):
            parser.error(f"--rows: {name!r} given twice")
        try:
            rows.append(Row(name, shlex.split(overrides)))
        except ValueError as e:
            parser.error(f"--rows: {name}: {e}")
    return rows


@dataclass
class Prepared:
    """What a row's runs need: its config, its episodes and the pair it must load."""

    app: object
    episodes: int
    models_dir: str | None
    pair_id: str | None


def prepare(row: Row, common: list[str]) -> Prepared:
    """The row's config and pair, checked before any episode runs (a bad key or a missing pair
    fails here, naming the row and the key or folder)."""
    from hydra.errors import HydraException

    from pipeline.config import compose_in_process
    from pipeline.evaluation import grid_cells, uses_models
    from pipeline.predictors.artifact import read_manifest
    from pipeline.predictors.source import models_folder

    try:
        app = compose_in_process("plan_eval", [*common, *row.overrides, "jobs=1"])  # one process: a vehicle runs one planner
    except (HydraException, UserError) as e:  # an override Hydra cannot parse or apply; a ConfigError naming its key
        raise DecisionTimeError(f"--rows {row.name}: {e}") from None
    cells = grid_cells(app.scenario)
    models_dir = pair_id = None
    if uses_models(app):
        models_dir = str(models_folder(app.predictor, app.paths, app.tracking))
        pair_id = read_manifest(models_dir).get("pair_id")
    return Prepared(app, len(cells) if cells else app.episodes, models_dir, pair_id)


def measure(row: Row, prepared: Prepared, repeat: int) -> None:
    """One run of the row's episodes in this process; appends its decision times and checks that
    it made the decisions of the row's first run."""
    from pipeline.evaluation import run_share
    from pipeline.stage import CoreMeter

    with CoreMeter() as meter:
        share = run_share(prepared.app, prepared.models_dir, 0, prepared.episodes, progress=True, pair_id=prepared.pair_id)
    times = np.asarray(share.decision_ms, dtype=float)
    if len(times) == 0:
        raise DecisionTimeError(f"--rows {row.name}: its planner recorded no decision times (a planner that decides in plan_eval, e.g. an MPC one)")
    actions = share.transitions.loc[share.transitions["role"] == "cav", "action"].to_numpy()
    outcomes = [bool(r.success) for r in share.results]
    if row.runs and (len(times) != len(row.runs[0]) or not np.array_equal(actions, row.actions) or outcomes != row.outcomes):
        raise DecisionTimeError(f"--rows {row.name}: repeat {repeat} made other decisions than repeat 0 on the same episodes "
                                "(the planner is not deterministic here), so its decisions cannot be matched")  # fmt: skip
    row.runs.append(times)
    row.busy_cores.append(meter.busy_cores)
    row.actions, row.outcomes = actions, outcomes
    if share.model_evaluations:
        row.evaluations = float(np.mean(share.model_evaluations))


def percentiles(times: np.ndarray) -> tuple[float, float]:
    return float(np.percentile(times, 50)), float(np.percentile(times, 99))


def summary(rows: list[Row], reference: str) -> list[dict]:
    """Per row: success, each run's p50 / p99 and busy cores, and the p50 / p99 of each
    decision's least time, with the p99 ratios to the reference row's."""
    ref = next(r for r in rows if r.name == reference)
    ref_least_p99 = percentiles(ref.least())[1]
    ref_run_p99 = float(np.median([percentiles(t)[1] for t in ref.runs]))
    out = []
    for row in rows:
        least_p50, least_p99 = percentiles(row.least())
        run_p99 = [percentiles(t)[1] for t in row.runs]
        out.append({
            "row": row.name,
            "episodes": len(row.outcomes),
            "success": float(np.mean(row.outcomes)),
            "decisions": len(row.runs[0]),
            "evaluations": row.evaluations,
            "run_p50": [percentiles(t)[0] for t in row.runs],
            "run_p99": run_p99,
            "busy_cores": row.busy_cores,
            "least_p50": least_p50,
            "least_p99": least_p99,
            "least_p99_ratio": least_p99 / ref_least_p99,
            "run_p99_ratio": float(np.median(run_p99)) / ref_run_p99,
        })  # fmt: skip
    return out


def _ms(values) -> str:
    return " / ".join(f"{v:.1f}" for v in values)


def table(results: list[dict], reference: str) -> list[str]:
    lines = [f"| row | success | decisions | model evaluations a decision | each run: p50 ms | each run: p99 ms | each run: cores busy "
             f"| least of the runs: p50 / p99 ms | p99 / {reference}'s: least, median run |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for r in results:
        evals = "-" if r["evaluations"] is None else f"{r['evaluations']:,.0f}"
        busy = " / ".join("-" if b is None else f"{b:.1f}" for b in r["busy_cores"])
        lines.append(f"| {r['row']} | {r['success']:.1%} ({r['episodes']}) | {r['decisions']:,} | {evals} | {_ms(r['run_p50'])} | {_ms(r['run_p99'])} "
                     f"| {busy} of {os.cpu_count()} | {r['least_p50']:.1f} / {r['least_p99']:.1f} | {r['least_p99_ratio']:.2f}x, {r['run_p99_ratio']:.2f}x |")  # fmt: skip
    return lines


def verdicts(results: list[dict], target_ms: float) -> list[str]:
    """One line per row: the target against the least times, and against each run."""
    lines = []
    for r in results:
        met = sum(p <= target_ms for p in r["run_p99"])
        lines.append(f"{r['row']}: p99 of each decision's least time <= {target_ms:g} ms: {'yes' if r['least_p99'] <= target_ms else 'NO'} "
                     f"({r['least_p99']:.1f} ms); p99 of one run <= {target_ms:g} ms in {met} of {len(r['run_p99'])} runs ({_ms(r['run_p99'])} ms)")  # fmt: skip
    return lines


def figure(rows: list[Row], path: Path) -> Path:
    """The share of decisions slower than t: each run thin, each decision's least time thick."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, row in enumerate(rows):
        colour = f"C{k}"
        for times in row.runs:
            t = np.sort(times)
            ax.plot(t, 1 - np.arange(len(t)) / len(t), color=colour, lw=0.8, alpha=0.5)
        t = np.sort(row.least())
        ax.plot(t, 1 - np.arange(len(t)) / len(t), color=colour, lw=2.2, label=f"{row.name}: least of {len(row.runs)} runs (thin: each run)")
    ax.axhline(0.01, color="grey", ls=":", lw=1)
    ax.set(yscale="log", xlabel="decision time t [ms]", ylabel="share of decisions slower than t", ylim=(0.5 / max(len(r.runs[0]) for r in rows), 1.05))
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", nargs="+", required=True, metavar="NAME=OVERRIDES", help="configurations, each with its plan_eval overrides")
    parser.add_argument("--repeats", type=int, default=3, help="runs of every row on the same episodes (at least 2)")
    parser.add_argument("--reference", help="the row the ratios are against (default: the first)")
    parser.add_argument("--target-ms", type=float, default=20.0, help="the p99 target the verdict lines check")
    parser.add_argument("--page", type=page_name, help="publish as docs/results/PAGE.md")
    parser.add_argument("--results-dir", type=Path, default=RESULTS_DIR)
    parser.add_argument("--command", help="the command the page names (default: this one); for scripts that call it")
    parser.add_argument("overrides", nargs="*", help="plan_eval overrides common to every row")
    args = parser.parse_args(argv)
    rows = parse_rows(parser, args.rows)
    reference = args.reference or rows[0].name
    if reference not in (r.name for r in rows):
        parser.error(f"--reference: {reference!r} is not one of the rows ({', '.join(r.name for r in rows)})")
    if args.repeats < 2:
        parser.error(f"--repeats: at least 2 (a decision's least time needs two runs of it), got {args.repeats}")
    start = time.perf_counter()
    try:
        prepared = {row.name: prepare(row, args.overrides) for row in rows}
        for repeat in range(args.repeats):
            for row in rows:
                measure(row, prepared[row.name], repeat)
                p50, p99 = percentiles(row.runs[-1])
                print(f"repeat {repeat}, {row.name}: p50 {p50:.2f} ms, p99 {p99:.2f} ms ({row.busy_cores[-1] or 0:.1f} of {os.cpu_count()} cores busy)", flush=True)
    except UserError as e:  # DecisionTimeError, ArtifactError (a missing or mismatched pair or value): named
        sys.exit(f"decision_time: {e}")
    results = summary(rows, reference)
    lines, checks = table(results, reference), verdicts(results, args.target_ms)
    print("\n" + "\n".join(lines) + "\n\n" + "\n".join(checks))
    if args.page:
        publish(args, sys.argv[1:] if argv is None else argv, rows, lines, checks)
    print(f"total runtime {time.perf_counter() - start:.0f} s")


def publish(args, argv: list[str], rows: list[Row], lines: list[str], checks: list[str]) -> None:
    episodes = len(rows[0].outcomes)
    common = " ".join(args.overrides) or "(none)"
    body = "\n".join([
        f"Every row drove the same {episodes} episodes (common overrides: `{common}`) {args.repeats} times, one row after the other "
        "and in one process; every repeat of a row made the same decisions. A decision's least time over the runs is the "
        "planner's own work; a single run's p99 includes the host's interruptions.",
        "",
        *lines,
        "",
        *[f"- {c}" for c in checks],
        "",
        f"![share of decisions slower than t]({args.page}_tail.png)",
    ])  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        plot = figure(rows, Path(tmp) / "tail.png")
        page = write_results_page(args.page, "Decision times, each decision timed in several runs", body,
                                  command=args.command or module_command("benchmarks.decision_time", argv),
                                  episodes=f"{episodes} a row, each {args.repeats} times", folder=args.results_dir,
                                  figures={f"{args.page}_tail.png": plot})  # fmt: skip
    print(f"results page: {page}")


if __name__ == "__main__":
    main()
