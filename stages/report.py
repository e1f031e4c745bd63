"""report: the paper's Figure 5 from a sweep's MLflow runs, plus CSV and markdown tables.

    python -m stages.report [report.experiment=<sweep experiment name>]

Reads the child runs of a plan_eval sweep from MLflow alone (default: the most recently
created sweep experiment), writes `success_heatmaps.png`, `success_lines.png`,
`success.csv` and `success.md` (with the authors' reference values beside ours) in the run
directory, and logs them as artifacts of the sweep's parent run.
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from pipeline.config import validate
from pipeline.io import write_text_atomic
from pipeline.reporting.sweep_report import heatmaps, lines, markdown, runs_table
from pipeline.stage import check_outputs, main_of
from pipeline.tracking import SWEEP_TAG, Tracker

log = logging.getLogger(__name__)


class ReportError(RuntimeError):
    pass


def _runs(tracker: Tracker, exp):
    """(all runs frame, finished child runs frame) of one sweep experiment."""
    import mlflow

    mlflow.set_tracking_uri(tracker.uri)
    runs = mlflow.search_runs(experiment_ids=[exp.experiment_id])
    if "tags.mlflow.parentRunId" not in runs:
        return runs, runs.iloc[:0]
    children = runs[runs["tags.mlflow.parentRunId"].notna()]
    return runs, children[children["status"] == "FINISHED"]


def find_sweep(tracker: Tracker, name: str | None):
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


def run(cfg: DictConfig) -> dict:
    app = validate(cfg)
    out = Path(app.paths.run_dir)
    check_outputs([("paths.run_dir", out)])
    tracker = Tracker.from_config(app.tracking)
    exp, runs, children = find_sweep(tracker, app.report.experiment)
    job_runs = runs[runs["tags.mlflow.parentRunId"].notna()]
    parents = runs[runs[f"tags.{SWEEP_TAG}"].notna()] if f"tags.{SWEEP_TAG}" in runs else runs.iloc[:0]
    table = runs_table(children)
    files = [heatmaps(table, out / "success_heatmaps.png"), lines(table, out / "success_lines.png")]
    write_text_atomic(out / "success.csv", table.to_csv(index=False))
    failed = len(job_runs) - len(children)
    counts = f"{len(children)} finished job(s), {failed} failed or unfinished"
    write_text_atomic(out / "success.md", f"# Success rate, sweep `{exp.name}`\n\n{counts}\n\n" + markdown(table))
    files += [out / "success.csv", out / "success.md"]
    client = tracker.client()
    for parent_id in parents["run_id"]:
        for f in files:
            client.log_artifact(parent_id, str(f), "report")
    return {
        "experiment": exp.name,
        "jobs": len(table),
        "jobs_failed": failed,
        "cells": int(table.groupby(["speed", "n", "h"]).ngroups),
        "report_dir": str(out),
    }


def _summary(m: dict) -> str:
    text = (Path(m["report_dir"]) / "success.md").read_text()
    return f"report of {m['experiment']} ({m['jobs']} finished jobs, {m['jobs_failed']} failed) -> {m['report_dir']}/success.md\n{text}"


main = main_of("report", run, _summary)

if __name__ == "__main__":
    main()
