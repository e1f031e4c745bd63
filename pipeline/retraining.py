"""Rounds of the paper's retraining loop (Algorithm 1, last line), as DAgger aggregates them.

Round k drives the configured planner with the previous round's pair for
`retrain.collect_episodes` episodes at each of `retrain.collect_speeds` (seeds
`retrain.collect_seed + k`, which no evaluation uses), writes those transitions as experience
buffers, and refits the pair on the warm-up plus every experience buffer so far, continuing
from the previous round's weights (or from scratch).
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import os
from pathlib import Path

import pandas as pd

from pipeline.config import AppConfig, recorded_config
from pipeline.data.buffer import read_buffers, write_buffer
from pipeline.training import FitResult, fit_agents, save_artifacts

log = logging.getLogger(__name__)


def experience_buffers(app: AppConfig) -> list[Path]:
    """The experience buffers already in `paths.experience_dir`, by name."""
    return sorted(Path(app.paths.experience_dir).glob("*.parquet"))


def collect(app: AppConfig, pair_dir: Path, round_: int, pair_id: str | None = None) -> list[tuple[AppConfig, pd.DataFrame]]:
    """Round `round_`'s planning experience with the pair in `pair_dir` (`pair_id`: the one it
    must still hold): one frame per speed, each speed's episodes shared among `retrain.jobs`
    processes (`evaluate`'s shares: the episodes are the same whatever their number)."""
    from pipeline.evaluation import evaluate

    rt = app.retrain
    out = []
    for v in rt.collect_speeds:
        cell = dataclasses.replace(app, speed=float(v), episodes=rt.collect_episodes, seed=rt.collect_seed + round_,
                                   scenario=dataclasses.replace(app.scenario, speed=float(v)))  # fmt: skip
        frame = evaluate(cell, models_dir=str(pair_dir), progress=False, jobs=min(rt.jobs, os.cpu_count() or 1), pair_id=pair_id)[1]
        log.info("round %d collected %d episodes at %g m/s", round_, frame["episode"].nunique(), cell.speed)
        out.append((cell, frame))
    return out


def refit(app: AppConfig, previous: dict, experience: list[Path], log_metrics=None) -> tuple[FitResult, int]:
    """The pair `previous` (agent -> predictor, left untouched) refitted on the warm-up plus
    `experience` (from its weights, or anew with `retrain.from_scratch`); returns the fit and
    the number of episodes it saw."""
    rt = app.retrain
    merged = read_buffers([Path(app.paths.warmup_buffer), *experience])
    fit = fit_agents(
        app.predictor, merged, window=app.window, seed=app.seed, init=None if rt.from_scratch else copy.deepcopy(previous),
        metric_prefix="after_", epochs=None if rt.from_scratch else rt.epochs, lr=None if rt.from_scratch else rt.lr,
        log_metrics=log_metrics,
    )  # fmt: skip
    return fit, int(merged["episode"].nunique())


def run_rounds(app: AppConfig, start: dict, start_dir: Path, rounds_dir: Path, *, log_metrics=None) -> tuple[FitResult, int, list[Path]]:
    """The pair `start` (published in `start_dir`) refitted `retrain.rounds` times, each round on
    freshly collected experience added to what came before (round k's pair is kept in
    `rounds_dir/round-<k>`, where the next round's collection loads it); with 0 rounds, refitted
    once on the buffers already in `paths.experience_dir`. Returns the last fit, the episodes it
    saw and every experience buffer it was trained on. `log_metrics(metrics, step)` receives
    each epoch's losses, steps counted across rounds."""
    rt = app.retrain
    experience = experience_buffers(app)
    pair, pair_dir, epochs = start, start_dir, (app.predictor.epochs if rt.from_scratch else rt.epochs)
    for k in range(1, max(rt.rounds, 1) + 1):
        if rt.rounds:
            start_id = start["cav"].meta.get("pair_id") if k == 1 else None  # the stage's input, checked at its start
            for cell, frame in collect(app, pair_dir, k, pair_id=start_id):
                path = Path(app.paths.experience_dir) / f"round-{k}-v{cell.speed:g}.parquet"
                experience.append(write_buffer(frame, path, config=recorded_config(cell, "retrain"), exclusive=True))
        offset = (k - 1) * epochs
        step_log = None if log_metrics is None else (lambda m, epoch, offset=offset: log_metrics(m, offset + epoch))
        fit, episodes = refit(app, pair, experience, step_log)
        if k < rt.rounds:  # the last round's pair is the stage's output
            pair, pair_dir = fit.predictors, save_artifacts(fit.predictors, rounds_dir / f"round-{k}", {"round": k}, fit.metrics)
        log.info("round %d/%d: refitted on %d episodes", k, max(rt.rounds, 1), episodes)
    return fit, episodes, experience
