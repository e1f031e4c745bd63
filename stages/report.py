"""report: the paper's Figure 5 from a sweep's MLflow runs, plus CSV and markdown tables.

    python -m stages.report [report.experiment=<sweep experiment name>]

Reads the child runs of a plan_eval sweep from MLflow alone (default: the most recently
created sweep experiment), writes `success_heatmaps.png`, `success_lines.png`,
`success.csv` and `success.md` (with the authors' reference values beside ours) in the run
directory, and logs them as artifacts of the sweep's parent run. `report.page=<name>` also
publishes the tables and the heatmaps as `<report.results_dir>/<name>.md` (a results page).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from omegaconf import DictConfig

from pipeline.config import validate
from pipeline.io import write_text_atomic
from pipeline.reporting.results import write_results_page
from pipeline.reporting.sweep_report import failed_jobs, find_sweep, heatmaps, lines, markdown, runs_table, swept_keys
from pipeline.stage import check_outputs, command_of, main_of
from pipeline.tracking import SWEEP_TAG, Tracker



def run(cfg: DictConfig) -> dict:
    app = validate(cfg)
    out = Path(app.paths.run_dir)
    check_outputs([("paths.run_dir", out)] + ([("report.results_dir", Path(app.report.results_dir))] if app.report.page else []))
    tracker = Tracker.from_config(app.tracking)
    exp, runs, children = find_sweep(tracker, app.report.experiment)
    job_runs = runs[runs["tags.mlflow.parentRunId"].notna()]
    parents = runs[runs[f"tags.{SWEEP_TAG}"].notna()] if f"tags.{SWEEP_TAG}" in runs else runs.iloc[:0]
    table = runs_table(children, swept_keys(parents))
    files = [heatmaps(table, out / "success_heatmaps.png"), lines(table, out / "success_lines.png")]
    write_text_atomic(out / "success.csv", table.to_csv(index=False))
    failed = failed_jobs(parents, job_runs, children)
    counts = f"{len(children)} finished job(s), {failed} failed or never ran"
    write_text_atomic(out / "success.md", f"# Success rate, sweep `{exp.name}`\n\n{counts}\n\n" + markdown(table))
    files += [out / "success.csv", out / "success.md"]
    page = _publish(app, exp.name, counts, table, files[0]) if app.report.page else None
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
        "page": str(page) if page else None,
    }


def _publish(app, experiment: str, counts: str, table, heatmaps_png: Path) -> Path:
    """The tables as a results page, the heatmaps beside it."""
    figure = f"{app.report.page}_heatmaps.png"
    body = f"Sweep `{experiment}`: {counts}.\n\n![success against n and h]({figure})\n\n" + markdown(table)
    command = command_of("report", f"report.experiment={experiment}", f"report.page={app.report.page}")
    total = table["episodes"].sum(min_count=1) if "episodes" in table else float("nan")
    episodes = f"{int(total)} episodes over {len(table)} jobs" if pd.notna(total) else f"{len(table)} jobs"
    return write_results_page(app.report.page, "The paper's grid (Figure 5): success against n and h", body, command=command,
                              episodes=episodes, folder=Path(app.report.results_dir), figures={figure: heatmaps_png})  # fmt: skip


def _summary(m: dict) -> str:
    text = (Path(m["report_dir"]) / "success.md").read_text()
    published = f"; results page {m['page']}" if m["page"] else ""
    return f"report of {m['experiment']} ({m['jobs']} finished jobs, {m['jobs_failed']} failed) -> {m['report_dir']}/success.md{published}\n{text}"


main = main_of("report", run, _summary)

if __name__ == "__main__":
    main()
