"""report: the paper's Figure 5 from a sweep's MLflow runs, plus CSV and markdown tables.

    python -m stages.report [report.experiment=<sweep experiment name>]

Reads the child runs of a plan_eval sweep from MLflow alone (default: the most recently
created sweep experiment), writes `success_heatmaps.png`, `success_lines.png`,
`success.csv` and `success.md` (with the authors' reference values beside ours) in the run
directory, and logs them as artifacts of the sweep's parent run.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig

from pipeline.config import validate
from pipeline.reporting.sweep_report import heatmaps, lines, markdown, runs_table
from pipeline.sweep import SWEEP_TAG
from pipeline.tracking import Tracker


class ReportError(RuntimeError):
    pass


def find_sweep(mlflow, name: str | None):
    """The sweep experiment called `name`, else the most recently created sweep experiment."""
    if name:
        exp = mlflow.get_experiment_by_name(name)
        if exp is None:
            raise ReportError(f"report.experiment: no MLflow experiment named {name!r}")
        return exp
    sweeps = [e for e in mlflow.search_experiments() if "-sweep/" in e.name]
    if not sweeps:
        raise ReportError("report.experiment: no sweep experiment in the tracking store; run a multirun first")
    return max(sweeps, key=lambda e: e.creation_time or 0)


def run(cfg: DictConfig) -> dict:
    app = validate(cfg)
    tracker = Tracker.from_config(app.tracking)
    mlflow = tracker.client()
    exp = find_sweep(mlflow, app.report.experiment)
    runs = mlflow.search_runs(experiment_ids=[exp.experiment_id])
    if "tags.mlflow.parentRunId" not in runs or runs["tags.mlflow.parentRunId"].isna().all():
        raise ReportError(f"report.experiment: experiment {exp.name!r} has no job runs")
    children = runs[runs["tags.mlflow.parentRunId"].notna()]
    parents = runs[runs[f"tags.{SWEEP_TAG}"].notna()] if f"tags.{SWEEP_TAG}" in runs else runs.iloc[:0]
    table = runs_table(children)
    out = Path(app.paths.run_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [heatmaps(table, out / "success_heatmaps.png"), lines(table, out / "success_lines.png")]
    table.to_csv(out / "success.csv", index=False)
    (out / "success.md").write_text(f"# Success rate, sweep `{exp.name}`\n\n" + markdown(table))
    files += [out / "success.csv", out / "success.md"]
    client = mlflow.tracking.MlflowClient()
    for parent_id in parents["run_id"]:
        for f in files:
            client.log_artifact(parent_id, str(f), "report")
    return {"experiment": exp.name, "jobs": len(table), "cells": int(table.groupby(["speed", "n", "h"]).ngroups), "report_dir": str(out)}


@hydra.main(version_base="1.3", config_path="../conf", config_name="report")
def main(cfg: DictConfig) -> None:
    m = run(cfg)
    print(f"report of {m['experiment']} ({m['jobs']} jobs) -> {m['report_dir']}/success.md")
    print((Path(m["report_dir"]) / "success.md").read_text())


if __name__ == "__main__":
    main()
