"""regulatory_report: the regulation's criteria, cell by cell, from a plan_eval sweep over the grids.

    python -m stages.plan_eval -m hydra/launcher=basic \\
        +configuration=default,paper,cc_driver,aeb,brake,keep \\
        scenario=r157_cut_in,r157_cut_out,r157_lead_brake,ncap_ccrb scenario.friction_coefficient=1.0,0.6
    python -m stages.regulatory_report [regulatory.experiments=[<sweep experiment>]]

Reads the sweep's finished child runs from MLflow alone: each run's `configuration` param and
its `episodes.csv` artifact (one row per cell). Judges every cell against the reference
configuration (`regulatory.reference`, the C&C model: `pipeline.regulatory`), and writes, per road
(dry, wet), the per-family summary, the checks of the targets for `regulatory.candidates`, the
cells each configuration loses against the C&C model, the pass/fail matrices over each family's
two main axes (a table and a figure) and the criticality measures: `regulatory.md`, `cells.csv`
and `regulatory_<road>.png` in the run folder, logged to the sweeps' parent runs, and published
as `<regulatory.results_dir>/<regulatory.page>.md` with its figures.
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig

from pipeline.config import validate
from pipeline.episodes import EPISODES_FILE
from pipeline.io import write_text_atomic
from pipeline.regulatory import CriteriaError, cell_outcomes, failures, summary, target_checks, verdicts
from pipeline.reporting import regulatory_report as rr
from pipeline.reporting.results import write_results_page
from pipeline.reporting.sweep_report import ReportError
from pipeline.sim.families import FAMILIES, grid_families
from pipeline.stage import check_outputs, command_of, main_of
from pipeline.tracking import SWEEP_TAG, Tracker

log = logging.getLogger(__name__)


def _sweeps(tracker: Tracker, names: list[str]) -> list:
    client = tracker.client()
    if names:
        found = []
        for name in names:
            exp = client.get_experiment_by_name(name)
            if exp is None:
                raise ReportError(f"regulatory.experiments: no MLflow experiment named {name!r}")
            found.append(exp)
        return found
    sweeps = sorted((e for e in client.search_experiments() if "plan_eval-sweep/" in e.name), key=lambda e: e.creation_time or 0, reverse=True)
    for exp in sweeps:
        if tracker.search_all_runs([exp.experiment_id], filter_string="params.configuration != ''"):
            return [exp]
    raise ReportError("regulatory.experiments: no plan_eval sweep with runs of named configurations (+configuration=...)")


def load_episodes(tracker: Tracker, experiments: list, work: Path) -> tuple[pd.DataFrame, list[str], int]:
    """(episode rows of every finished child run with a configuration, the sweeps' plan_eval
    commands from their parent runs, jobs not finished)."""
    client = tracker.client()
    frames, commands, unfinished = [], [], 0
    for exp in experiments:
        for run in tracker.search_all_runs([exp.experiment_id]):
            tags, params = run.data.tags, run.data.params
            if SWEEP_TAG in tags:
                commands.append(f"python -m stages.plan_eval -m {tags.get('overrides', '')}".strip())
                continue
            if tags.get("stage") != "plan_eval" or not params.get("configuration"):
                continue
            if run.info.status != "FINISHED":
                unfinished += 1
                continue
            local = client.download_artifacts(run.info.run_id, EPISODES_FILE, str(work))
            frame = pd.read_csv(local, keep_default_na=False, na_values=[""])
            Path(local).unlink()
            frame["configuration"] = params["configuration"]
            frame["run_id"] = run.info.run_id
            frames.append(frame)
    if not frames:
        raise ReportError(f"regulatory.experiments: {[e.name for e in experiments]} hold no finished plan_eval run with a configuration")
    return pd.concat(frames, ignore_index=True), commands, unfinished


def _order(configurations, app) -> list[str]:
    """The candidates first, then the others, the reference and the baseline last."""
    fixed = [*app.regulatory.candidates]
    tail = [c for c in (app.regulatory.reference, app.regulatory.baseline) if c in configurations and c not in fixed]
    middle = sorted(c for c in configurations if c not in fixed and c not in tail)
    return [c for c in fixed if c in configurations] + middle + tail


def build(judged: pd.DataFrame, app, out: Path, figures_dir: Path) -> tuple[str, list[Path], list[dict]]:
    """(markdown body, figure paths, target checks) of the judged cells."""
    table = summary(judged)
    configurations = _order(set(judged["configuration"]), app)
    main_axes = {name: FAMILIES[name].params.MAIN_AXES for name in grid_families()}
    body, figures, all_checks = [], [], []
    for road in [r for r in ("dry", "wet") if r in set(judged["road"])] + sorted(set(judged["road"]) - {"dry", "wet"}):
        here = table[table["road"] == road].copy()
        present = [c for c in configurations if c in set(here["configuration"])]  # those run on this road
        here["configuration"] = pd.Categorical(here["configuration"], present, ordered=True)
        here = here.sort_values(["family", "configuration"])
        body.append(f"## {road.capitalize()} road\n")
        body.append(f"Per family and configuration (a cell is preventable when `{app.regulatory.reference}` avoids it):\n")
        body.append(rr.summary_markdown(here.drop(columns=["road"])) + "\n")
        for candidate in app.regulatory.candidates:
            checks = [c for c in target_checks(table, judged, candidate, app.regulatory.reference, app.regulatory.baseline) if c["road"] == road]
            all_checks += [{**c, "candidate": candidate} for c in checks]
            body.append(f"Targets for `{candidate}`:\n\n" + rr.checks_markdown(checks) + "\n")
        body.append("Cells lost against the C&C model (it avoids them, the configuration collides):\n")
        for configuration in present:
            lost = failures(judged[judged["road"] == road], configuration)
            body.append(f"- `{configuration}` ({len(lost)}):" + ("" if len(lost) else " none"))
            for family, cells in lost.groupby("family", sort=False):
                names = ", ".join(f"{r.cell} ({r.collision})" for r in cells.itertuples())
                body.append(f"  - {family} ({len(cells)}): {names}")
        body.append("")
        name = f"{app.regulatory.page}_{road}.png"
        figures.append(rr.matrices_figure(judged, road, present, main_axes, figures_dir / name))
        body.append(f"![pass/fail matrices, {road} road]({name})\n")
        body.append("Pass/fail matrices over each family's two main axes (`avoided/cells` over the other axes; `!`: a cell lost against the C&C model):\n")
        for family in main_axes:
            if family in set(judged.loc[judged["road"] == road, "family"]):
                body.append(f"### {family} ({road})\n\n" + rr.matrix_markdown(judged, road, family, present, main_axes[family]) + "\n")
        body.append(f"Criticality ({road}): median over cells of each episode's value (where finite):\n")
        body.append(rr.criticality_markdown(judged, road, present) + "\n")
    return "\n".join(body), figures, all_checks


def run(cfg: DictConfig) -> dict:
    app = validate(cfg)
    out = Path(app.paths.run_dir)
    results = Path(app.regulatory.results_dir)
    check_outputs([("paths.run_dir", out), ("regulatory.results_dir", results)])
    tracker = Tracker.from_config(app.tracking)
    experiments = _sweeps(tracker, app.regulatory.experiments)
    with tempfile.TemporaryDirectory(dir=out) as work:
        episodes, commands, unfinished = load_episodes(tracker, experiments, Path(work))
    try:
        judged = verdicts(cell_outcomes(episodes), app.regulatory.reference)
    except CriteriaError as e:
        raise ReportError(str(e)) from None
    unknown = sorted(set(app.regulatory.candidates) - set(judged["configuration"]))
    if unknown:
        raise ReportError(f"regulatory.candidates: {unknown} not among the sweep's configurations {sorted(set(judged['configuration']))}")
    body, figures, checks = build(judged, app, out, out)  # published beside the page once it is written
    names = ", ".join(f"`{e.name}`" for e in experiments)
    intro = (
        f"Sweep(s) {names}: {judged['run_id'].nunique()} runs, {len(judged)} episodes (one per cell), "
        f"{unfinished} job(s) not finished. Evaluations:\n\n" + "\n".join(f"    {c}" for c in sorted(set(commands))) +
        "\n\nCriteria and grids: docs/regulatory.md.\n"
    )  # fmt: skip
    command = command_of("regulatory_report", *([f"regulatory.experiments=[{','.join(app.regulatory.experiments)}]"] if app.regulatory.experiments else []))
    per_road = judged.groupby("road")["cell"].size().to_dict()
    episodes_note = "; ".join(f"{road}: {n} episodes" for road, n in per_road.items()) + " (one per cell and configuration)"
    page = write_results_page(app.regulatory.page, "Regulatory test catalogue: UN R157 and Euro NCAP CCRb grids", intro + "\n" + body,
                              command=command, episodes=episodes_note, folder=results, figures={f.name: f for f in figures})  # fmt: skip
    cells_csv = write_text_atomic(out / "cells.csv", judged.drop(columns=["run_id"]).to_csv(index=False))
    local_md = write_text_atomic(out / "regulatory.md", page.read_text())
    client = tracker.client()
    for exp in experiments:
        for parent in tracker.search_all_runs([exp.experiment_id]):
            if SWEEP_TAG in parent.data.tags:
                for f in (local_md, cells_csv, *figures):
                    client.log_artifact(parent.info.run_id, str(f), "regulatory_report")
    missed = [c for c in checks if not c["met"]]
    return {
        "experiments": ", ".join(e.name for e in experiments),
        "runs": int(judged["run_id"].nunique()),
        "cells": len(judged),
        "targets_checked": len(checks),
        "targets_missed": len(missed),
        "page": str(page),
    }


def _summary(m: dict) -> str:
    return f"regulatory report of {m['experiments']} ({m['runs']} runs, {m['cells']} cells): {m['targets_missed']} of {m['targets_checked']} target checks missed -> {m['page']}"


main = main_of("regulatory_report", run, _summary)

if __name__ == "__main__":
    main()
