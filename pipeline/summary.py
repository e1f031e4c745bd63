"""The main job's table: every planner the DVC pipeline evaluated, on the same episodes.

    python -m pipeline.summary [--publish]
    python -m pipeline.summary --rows LABEL=FOLDER ... [--rows ...] [--reference LABEL] [--page NAME]
    python -m pipeline.summary --rows LABEL=FOLDER ... --metrics KEY ... [--page NAME]

Reads each evaluation stage's folder under `outputs/dvc/` (`metrics.json` and `episodes.csv`
of each speed's run), prints one table (success with its Wilson 95% interval, per speed, the
exact McNemar p against the paper's method on the same episodes, crashes by kind, decision
time, peak CAV acceleration) and the retraining effect, and writes it as markdown to
`outputs/dvc/summary.md`. `--publish` also writes it as the results page
`docs/results/main.md` (command, commit, date and machine in its header).

With `--rows`, any evaluation folders (a plan_eval run or the jobs of its sweep) make the table,
each paired with the row labelled `--reference`; each `--rows` group is a table of its own
(titled by `--titles`). With `--metrics`, the rows are any stage's runs (e.g. train_predictors)
and the table holds those keys of each run's metrics.json.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from pipeline.config import REPO_ROOT
from pipeline.errors import UserError
from pipeline.episodes import COLLISION_KINDS, EPISODES_FILE
from pipeline.io import write_text_atomic
from pipeline.stats import paired_difference, wilson_interval

DVC_DIR = REPO_ROOT / "outputs" / "dvc"
REFERENCE = "paper"
METRIC_KEYS = ("decision_ms_p50", "decision_ms_p99", "cav_peak_accel_mps2")


class SummaryError(UserError, RuntimeError):
    """The pipeline's results are missing or unreadable; the message names the file."""


@dataclass(frozen=True)
class Row:
    stage: str  # folder under outputs/dvc (dvc.yaml's stage)
    label: str
    absent: str = ""  # what the table says when the stage has no results


ROWS = (
    Row("plan_eval_retrained", "default (escape, fcn retrained on planning experience)"),
    Row("plan_eval", "default before retraining (fcn on the warm-up only)"),
    Row("eval_paper", "paper (+experiment=paper: random shooting, n=30, h=3, linreg)"),
    Row("eval_brake", "brake (full braking at TTC < 1.5 s)"),
    Row("eval_cc_driver", "cc_driver (UN R157 careful and competent driver)"),
    Row("eval_oracle", "oracle (random shooting on the simulator itself)",
        absent="The oracle (a planner on copies of the simulator itself) is not in the main job: its decisions take "
               "tens of times as long, beyond the main job's budget of 8 minutes on 2 cores. "
               "`python -m stages.plan_eval -m speed=15,20,25 planner=oracle` runs it (random shooting on the simulator, "
               "n=30, h=10)."),  # fmt: skip
)


def _runs(folder: Path) -> list[Path]:
    """The run folders of one evaluation stage: the folder itself, or each job of its sweep."""
    if (folder / "metrics.json").exists():
        return [folder]
    return sorted((p for p in folder.iterdir() if (p / "metrics.json").exists()), key=lambda p: p.name) if folder.is_dir() else []


def load_row(folder: Path) -> tuple[pd.DataFrame, list[dict]] | None:
    """Every episode of a stage (seed, speed, success, collision...) and each run's metrics."""
    runs = _runs(folder)
    if not runs:
        return None
    frames, metrics = [], []
    for run in runs:
        episodes = run / EPISODES_FILE
        if not episodes.exists():
            raise SummaryError(f"{episodes}: missing (written by plan_eval beside metrics.json); rerun `dvc repro`")
        try:
            frame = pd.read_csv(episodes)
            timing = run / "timing.json"  # decision times: apart from metrics.json (they differ run to run)
            metrics.append({**json.loads((run / "metrics.json").read_text()), **(json.loads(timing.read_text()) if timing.exists() else {})})
        except (ValueError, OSError) as err:
            raise SummaryError(f"{run}: unreadable results ({err}); rerun `dvc repro`") from err
        missing = sorted({"seed", "speed", "success", "collision"} - set(frame.columns))
        lacking = sorted(k for k in METRIC_KEYS if not isinstance(metrics[-1].get(k), (int, float)))
        if missing or lacking:
            raise SummaryError(f"{run}: not plan_eval's results (missing {missing + lacking}); rerun `dvc repro`")
        _check_timing_context(metrics[-1], run / "timing.json")
        frames.append(frame)
    return pd.concat(frames, ignore_index=True), metrics


def _check_timing_context(metrics: dict, path: Path) -> None:
    """The timing context, where recorded: `cpus` and `episode_processes` whole numbers >= 1,
    `busy_cores` a number from 0 to `cpus`."""
    for key in ("cpus", "episode_processes"):
        value = metrics.get(key, 1)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise SummaryError(f"{path}: {key} must be a whole number >= 1, got {value!r}")
    if "busy_cores" in metrics:
        value, cpus = metrics["busy_cores"], metrics.get("cpus")
        if cpus is None or isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= cpus:
            raise SummaryError(f"{path}: busy_cores must be a number from 0 to cpus ({cpus}), got {value!r}")


def _outcomes(frame: pd.DataFrame) -> dict:
    return {(float(s), int(e)): bool(ok) for s, e, ok in zip(frame["speed"], frame["seed"], frame["success"])}


def _rate(frame: pd.DataFrame) -> str:
    k, n = int(frame["success"].sum()), len(frame)
    low, high = wilson_interval(k, n)
    return f"{k / n:.0%} ({low:.0%}-{high:.0%})"


def table(rows: dict[Row, tuple[pd.DataFrame, list[dict]]], reference_stage: str = f"eval_{REFERENCE}", reference_label: str = REFERENCE) -> pd.DataFrame:
    """One line per planner; McNemar against the reference (the paper's method) on the episodes both ran."""
    reference = next((v for r, v in rows.items() if r.stage == reference_stage), None)
    speeds = sorted({float(v) for frame, _ in rows.values() for v in frame["speed"]})
    lines = []
    for row, (frame, metrics) in rows.items():
        line = {"planner": row.label, "episodes": len(frame), "success (Wilson 95%)": _rate(frame)}
        for v in speeds:
            at = frame[frame["speed"] == v]
            line[f"{v:g} m/s"] = f"{at['success'].mean():.0%}" if len(at) else "-"
        line[f"vs {reference_label}: points, McNemar p"] = _versus(frame, reference[0]) if reference and row.stage != reference_stage else "-"
        kinds = frame["collision"].dropna().astype(str).value_counts()
        line["crashes (" + " / ".join(COLLISION_KINDS) + ")"] = " / ".join(str(int(kinds.get(k, 0))) for k in COLLISION_KINDS)
        line["decision p50 / p99 ms"] = (f"{max(m['decision_ms_p50'] for m in metrics):.1f} / "
                                         f"{max(m['decision_ms_p99'] for m in metrics):.1f}")  # fmt: skip
        line["cores busy"] = _busy(metrics)
        evaluations = [m["model_evaluations_per_decision"] for m in metrics if "model_evaluations_per_decision" in m]
        line["model evaluations per decision"] = f"{max(evaluations):,.0f}" if evaluations else "-"
        line["peak CAV accel m/s^2"] = f"{max(m['cav_peak_accel_mps2'] for m in metrics):.1f}"
        lines.append(line)
    return pd.DataFrame(lines)


def _busy(metrics: list[dict]) -> str:
    """The busiest run's mean busy cores while it timed its decisions, of its cores
    (`CoreMeter`: near the core count, the decisions shared the cores); "-" for runs that did
    not record it."""
    busy = [(m["busy_cores"], m["cpus"]) for m in metrics if "busy_cores" in m and "cpus" in m]
    if not busy:
        return "-"
    cores, cpus = max(busy)
    return f"{cores:.1f} of {cpus}"


def _versus(frame: pd.DataFrame, reference: pd.DataFrame) -> str:
    mine, ref = _outcomes(frame), _outcomes(reference)
    shared = set(mine) & set(ref)
    if not shared:
        return "no shared episodes"
    d = paired_difference({k: mine[k] for k in shared}, {k: ref[k] for k in shared})
    subset = "" if len(shared) == len(ref) else f" ({len(shared)} shared episodes)"
    return f"{d['difference_points']:+.0f}, p={d['mcnemar_p']:.2g}{subset}"


def markdown_table(frame: pd.DataFrame) -> str:
    cells = [list(map(str, frame.columns)), ["---"] * len(frame.columns), *[[str(v) for v in r] for r in frame.itertuples(index=False)]]
    return "\n".join("| " + " | ".join(line) + " |" for line in cells)


def retraining_lines(dvc_dir: Path, rows: dict) -> list[str]:
    """The retraining effect: success before and after on the same episodes, prediction errors."""
    path = dvc_dir / "retrain" / "metrics.json"
    by_stage = {r.stage: v for r, v in rows.items()}
    if "plan_eval" not in by_stage or "plan_eval_retrained" not in by_stage:
        return []
    before, after = by_stage["plan_eval"][0], by_stage["plan_eval_retrained"][0]
    d = paired_difference(_outcomes(after), _outcomes(before))
    lines = [f"Retraining: success {before['success'].mean():.0%} -> {after['success'].mean():.0%} on the same "
             f"{len(after)} episodes ({d['only_this_row']} won, {d['only_reference']} lost, McNemar p={d['mcnemar_p']:.2g})."]  # fmt: skip
    if path.exists():
        rt = json.loads(path.read_text())
        lines.append(
            f"{rt['rounds']} round{'s' if rt['rounds'] != 1 else ''} of retraining: the pair was refitted on {rt['merged_episodes']} episodes (warm-up and planning experience); on the "
            f"same validation episodes the 1-step position RMSE went {rt['before_cav_pos_rmse_1step_m']:.4f} -> "
            f"{rt['after_cav_pos_rmse_1step_m']:.4f} m (CAV) and {rt['before_hdv_pos_rmse_1step_m']:.4f} -> "
            f"{rt['after_hdv_pos_rmse_1step_m']:.4f} m (HDV)."
        )
    return lines


def pareto_figure(rows: dict[Row, tuple[pd.DataFrame, list[dict]]], path: Path, title: str) -> Path:
    """Success (Wilson 95% bars) against decision time p50 (the slowest speed's run, log axis),
    one labelled point a row: which planner buys its success with how much compute."""
    from pipeline.reporting.figures import plt, save_figure  # matplotlib (Agg) only when a figure is drawn

    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    for i, (row, (frame, metrics)) in enumerate(rows.items()):
        k, n = int(frame["success"].sum()), len(frame)
        low, high = wilson_interval(k, n)
        x, y = max(m["decision_ms_p50"] for m in metrics), k / n
        ax.errorbar(x, y, yerr=[[y - low], [high - y]], fmt="o", capsize=3)
        offset = (5, 4) if i % 2 == 0 else (5, -11)  # neighbours' labels above and below
        ax.annotate(row.label.split(" (")[0], (x, y), textcoords="offset points", xytext=offset, fontsize=8)
    ax.set_xscale("log")
    ax.set(xlabel="decision time p50 [ms] (log)", ylabel="success rate (Wilson 95%)", title=title, ylim=(-0.02, 1.02))
    ax.grid(alpha=0.3, which="both")
    return save_figure(fig, path, dpi=120)


def render(dvc_dir: Path = DVC_DIR, rows: tuple[Row, ...] = ROWS, reference_stage: str = f"eval_{REFERENCE}",
           reference_label: str = REFERENCE, figure: Path | None = None) -> tuple[str, int]:  # fmt: skip
    """The markdown table and notes, and the number of episodes a planner ran; `figure`: also
    the rows' success against decision time there (`pareto_figure`), linked below the table."""
    wanted = rows
    rows = {row: loaded for row in wanted if (loaded := load_row(dvc_dir / row.stage)) is not None}
    if not rows:
        raise SummaryError(f"no evaluation results under {dvc_dir}: run `dvc repro` (or `bash scripts/main.sh`) first")
    text = markdown_table(table(rows, reference_stage, reference_label))
    if figure is not None:
        pareto_figure(rows, figure, "success against decision time")
        text += f"\n\n![success against decision time]({figure.name})"
    notes = retraining_lines(dvc_dir, rows)
    full = max(len(frame) for frame, _ in rows.values())
    notes += [row.absent for row in wanted if row.absent and row not in rows]
    for row, (frame, _) in rows.items():
        if len(frame) < full:
            notes.append(f"{row.label.split(' (')[0]} ran on a subset: {len(frame)} of the {full} episodes (its run time).")
    return text + ("\n\n" + "\n".join(f"- {n}" for n in notes) if notes else ""), full


def parse_rows(pairs: list[str]) -> list[Row]:
    rows = []
    for pair in pairs:
        label, _, folder = pair.partition("=")
        if not label or not folder:
            raise SummaryError(f"--rows: expected label=folder, got {pair!r}")
        rows.append(Row(str(Path(folder).resolve()), label))
    return rows


def metrics_table(rows: list[Row], keys: list[str]) -> tuple[str, int]:
    """One line per run of each row: its label (and job) and `keys` of its metrics.json."""
    lines = []
    for row in rows:
        runs = _runs(Path(row.stage))
        if not runs:
            raise SummaryError(f"{row.stage}: no run with a metrics.json (row {row.label!r})")
        for run in runs:
            metrics = json.loads((run / "metrics.json").read_text())
            missing = [k for k in keys if k not in metrics]
            if missing:
                raise SummaryError(f"{run / 'metrics.json'}: no {', '.join(missing)}")
            label = row.label if len(runs) == 1 else f"{row.label} [{run.name}]"
            lines.append({"run": label, **{k: _number(metrics[k]) for k in keys}})
    return markdown_table(pd.DataFrame(lines)), len(lines)


def _number(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def compare(groups: list[list[str]], page: str | None, command: str = "", *, reference: str = REFERENCE,
            titles: list[str] | None = None, metrics: list[str] | None = None, results_dir: Path | None = None) -> None:
    """`--rows label=folder ...`: the same table over any sweep folders, each paired with the row
    labelled `reference`, one table per group (titled by `titles`); `metrics`: a table of those
    metrics.json keys instead; `--page NAME` publishes it as docs/results/NAME.md, its header
    naming `command`."""
    titles = list(titles or [])
    if titles and len(titles) != len(groups):
        raise SummaryError(f"--titles: {len(titles)} given for {len(groups)} --rows groups")
    texts, episodes = [], 0
    for i, pairs in enumerate(groups):
        rows = parse_rows(pairs)
        if metrics:
            text, count = metrics_table(rows, metrics)
        else:
            ref = next((r.stage for r in rows if r.label == reference), "")
            figure = None
            if page:  # beside the page, one a table
                from pipeline.reporting.results import RESULTS_DIR

                figure = (results_dir or RESULTS_DIR) / f"{page}_pareto{'' if len(groups) == 1 else f'_{i + 1}'}.png"
                figure.parent.mkdir(parents=True, exist_ok=True)
            text, count = render(Path("/"), tuple(rows), ref, reference, figure=figure)
        texts.append(f"### {titles[i]}\n\n{text}" if titles else text)
        episodes = max(episodes, count)
    text = "\n\n".join(texts)
    print(text)
    if page:
        from pipeline.reporting.results import write_results_page

        counted = f"{episodes} runs" if metrics else f"{episodes} a planner"
        path = write_results_page(page, page.replace("_", " ").capitalize(), text, command=command, episodes=counted, folder=results_dir)
        print(f"results page -> {path}")


def main(argv: list[str] | None = None) -> None:
    from pipeline.reporting.results import page_name

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--publish", action="store_true", help="also write docs/results/main.md and README's results block")
    parser.add_argument("--rows", nargs="+", action="append", metavar="LABEL=FOLDER",
                        help="tabulate these evaluation folders instead (repeat: one table per group)")  # fmt: skip
    parser.add_argument("--reference", default=REFERENCE, help="with --rows: the label of the row the others are paired with")
    parser.add_argument("--titles", nargs="+", help="with --rows: one title per --rows group")
    parser.add_argument("--metrics", nargs="+", metavar="KEY", help="with --rows: these metrics.json keys of any stage's runs")
    parser.add_argument("--page", type=page_name, help="with --rows: publish as docs/results/PAGE.md")
    parser.add_argument("--results-dir", type=Path, help="with --page: publish under this folder instead of docs/results")
    parser.add_argument("--command", help="with --page: the command that measured the rows, for the page's header")
    args = parser.parse_args(argv)
    try:
        if args.rows:
            from pipeline.reporting.results import module_command

            command = args.command or module_command("pipeline.summary", argv)  # every argument, to make it again
            return compare(args.rows, args.page, command, reference=args.reference, titles=args.titles,
                           metrics=args.metrics, results_dir=args.results_dir)  # fmt: skip
        text, episodes = render()
    except SummaryError as err:
        raise SystemExit(str(err)) from err
    write_text_atomic(DVC_DIR / "summary.md", text + "\n")
    print("\n=== crash avoidance on the same episodes (outputs/dvc/summary.md) ===\n")
    print(text)
    if args.publish:
        from pipeline.reporting.results import RESULTS_DIR, replace_block, write_results_page

        command = "bash scripts/main.sh && python -m pipeline.summary --publish"
        with_figure, _ = render(figure=RESULTS_DIR / "main_pareto.png")  # the page's figure sits beside it
        page = write_results_page("main", "The main job", with_figure + "\n", command=command, episodes=f"{episodes} a planner")
        stamp = f"Written by `{command}`; [docs/results/main.md](docs/results/main.md) names the commit, date and machine."
        replace_block(REPO_ROOT / "README.md", "results", f"{text}\n\n{stamp}")
        print(f"\nresults page -> {page}; README.md's results block updated")
    print("\nwhere to look:")
    print(f"  metrics and figures:  {DVC_DIR}/<stage>/")
    print(f"  models and buffers:   {REPO_ROOT / 'outputs' / 'models'}/, {REPO_ROOT / 'data'}/")
    print(f"  MLflow runs:          mlflow ui --backend-store-uri sqlite:///{REPO_ROOT / 'outputs' / 'mlflow.db'} --host 127.0.0.1  (experiment crash-avoidance/main-job: one child run per row and speed)")
    print("  the default at every speed, 100 fresh episodes each: bash scripts/speeds.sh")
    print("  the paper's grid:     python -m stages.plan_eval -m +experiment=paper_sweep && python -m stages.report")


if __name__ == "__main__":
    main()
