"""plan_eval: drive the CAV with the configured planner and measure crash avoidance.

    python -m stages.plan_eval [planner=<name>] [predictor=<name>] [+experiment=<name>]
                               [speed=20] [n=30] [h=3] [episodes=20] [scenario=mixed] [record=true]

Runs `episodes` seeded episodes (Algorithm 1, #3; a grid family: one per cell), writes
`metrics.json` (success rate, crash counts by what was hit, median of the episodes' minimum TTC,
the criticality measures' distributions, decision-time percentiles) and `episodes.csv` (one row
per episode: outcome, cell, criticality), logs both to MLflow, and adds the executed transitions
to the experience buffer for `retrain`.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig

from pipeline.config import AppConfig, recorded_config
from pipeline.data.buffer import write_buffer
from pipeline.evaluation import COLLISION_KINDS, EPISODES_FILE, drives_saved_policy, evaluate, uses_models
from pipeline.io import write_text_atomic
from pipeline.predictors.source import describe_models
from pipeline.stage import CoreMeter, episode_processes, main_of, stage_run

log = logging.getLogger(__name__)


def _inputs(app: AppConfig) -> None:
    terminal = app.planner.get("terminal_value")
    if isinstance(terminal, dict):  # the learned terminal value: a published value of this layout, before any episode
        from pipeline.value.model import check_value

        check_value(terminal["artifact"])


def _outputs(app: AppConfig) -> list[tuple[str, Path]]:
    folder = Path(app.paths.experience_file).parent
    return [("paths.experience_dir" if folder == Path(app.paths.experience_dir) else "paths.experience_file", folder)]


def _model(app: AppConfig) -> dict | None:
    if uses_models(app):
        return describe_models(app.predictor, app.paths, app.tracking, app.window)
    if drives_saved_policy(app):  # planner=sb3: its policy folder, checked before any episode
        from pipeline.peers.artifact import describe_policy

        return describe_policy(app.planner["policy"])
    return None


def run(cfg: DictConfig) -> dict:
    # offscreen SDL renders real frames without a display and without SDL's XDG_RUNTIME_DIR
    # complaint ("dummy" would give black frames)
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    extra = {"planner": cfg.planner["name"], "configuration": cfg.get("configuration") or ""}
    with stage_run(cfg, extra_params=extra, inputs=_inputs, outputs=_outputs, model=_model) as sr:
        app = sr.cfg
        rows: list[dict] = []
        jobs = episode_processes(app.jobs)
        with CoreMeter() as cores:  # how busy the cores were while decisions were timed
            metrics, transitions, frames = evaluate(app, models_dir=(sr.model or {}).get("folder"), record=app.record, episode_rows=rows, jobs=jobs,
                                                    pair_id=(sr.model or {}).get("pair_id"))
        metrics |= {"episode_processes": jobs, "cpus": os.cpu_count() or 1}
        if cores.busy_cores is not None:
            metrics["busy_cores"] = cores.busy_cores
        # one row per episode (seed, family, speed, cell, success, collision, criticality): paired
        # tests across runs, and what the regulatory report reads back from MLflow
        episodes = write_text_atomic(sr.run_dir / EPISODES_FILE, pd.DataFrame(rows).to_csv(index=False))
        sr.tracker.log_artifact(episodes)
        metrics["episodes_table"] = str(episodes)
        # a repeated run gets name-2.parquet, name-3.parquet...: experience is never overwritten
        config = recorded_config(app, "plan_eval")
        experience = write_buffer(transitions, Path(app.paths.experience_file), config=config, exclusive=True)
        log.info("experience -> %s (%d rows)", experience, len(transitions))
        metrics["experience"] = str(experience)
        if frames:
            from pipeline.reporting.animation import save_gif

            gif = save_gif(frames, sr.run_dir / "episode.gif")
            sr.tracker.log_artifact(gif, "figures")
            metrics["episode_gif"] = str(gif)
            log.info("animation of the first episode: %s", gif)
        return sr.finish(metrics)


def _summary(m: dict) -> str:
    crashes = ", ".join(f"{k} {m['crashes_' + k]}" for k in COLLISION_KINDS)
    return (
        f"success {m['success_rate']:.0%} over {m['episodes']} episodes (crashes: {crashes}); "
        f"decision p50 {m['decision_ms_p50']:.2f} ms, p99 {m['decision_ms_p99']:.2f} ms{_sharing(m)}"
    )


def _sharing(m: dict) -> str:
    n = m["episode_processes"]
    busy = f"; {m['busy_cores']:.1f} of {m['cpus']} cores busy" if "busy_cores" in m else ""
    return f" ({n} episode process{'es' if n > 1 else ''}{busy})"


main = main_of("plan_eval", run, _summary, objective="success_rate")

if __name__ == "__main__":
    main()
