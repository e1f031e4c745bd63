"""plan_eval: drive the CAV with the configured planner and measure crash avoidance.

    python -m stages.plan_eval [planner=mpc|cem|oracle|noop|brake|idm] [predictor=linreg]
                               [speed=20] [n=30] [h=3] [episodes=20] [scenario=mixed] [record=true]

Runs `episodes` seeded episodes (Algorithm 1, #3), writes `metrics.json` (success rate, crash
counts by what was hit, median of the episodes' minimum TTC, decision-time percentiles),
and adds the executed transitions to the experience buffer for `retrain`.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from pipeline.collect import episode_seeds, results_frame, run_episodes
from pipeline.config import AppConfig, recorded_config
from pipeline.data.buffer import write_buffer
from pipeline.data.recorder import EpisodeRecorder
from pipeline.planning.agents import build_planner
from pipeline.planning.cost import TTCCost
from pipeline.predictors.artifact import load_pair, read_manifest
from pipeline.predictors.source import describe_models, models_folder
from pipeline.stage import main_of, stage_run

log = logging.getLogger(__name__)

COLLISION_KINDS = ("at_fault", "lead", "follower", "road_edge")


class MinTTC:
    """Tracks each episode's minimum TTC [s] from the CAV to any HDV: true states, no cap,
    until the 3-circle footprints touch (the same measure whatever the planner's cost)."""

    def __init__(self):
        self.ttc = TTCCost(t_safe_s=np.inf, d_s_m=0.0, circles=3)
        self.per_episode: list[float] = []
        self._current = np.inf

    def on_step(self, env, obs, action) -> None:
        ttc = self.ttc.vehicle_ttc(obs[0, 0:2], obs[0, 2:4], obs[1:, 0:2], obs[1:, 2:4])
        self._current = min(self._current, float(ttc.min()))
        if env.steps >= env.max_steps or env.collision is not None:
            self.per_episode.append(self._current)
            self._current = np.inf


def evaluate(app: AppConfig, *, models_dir: str | None = None, record: bool = False, progress: bool | None = None):
    """Run the evaluation episodes; returns (metrics, transitions frame, rgb frames)."""
    rng = np.random.default_rng(app.seed)
    def load_models():
        folder = models_dir or models_folder(app.predictor, app.paths, app.tracking)
        return load_pair(folder, window=app.window, kind=app.predictor.kind)

    policy = build_planner(app, rng, load_models)
    recorder = EpisodeRecorder()
    min_ttc = MinTTC()
    frames: list[np.ndarray] = []

    def on_step(env, obs, action):
        first_episode = len(min_ttc.per_episode) == 0
        min_ttc.on_step(env, obs, action)
        if record and first_episode:  # up to and including the crash frame
            frames.append(env.render())

    render_mode = "rgb_array" if record else None
    results = run_episodes(
        app.scenario,
        policy,
        episode_seeds(app.seed, app.episodes),
        recorder=recorder,
        on_step=on_step,
        progress=progress,
        desc=f"{app.planner.name} v={app.speed} n={app.n} h={app.h}",
        render_mode=render_mode,
    )
    table = results_frame(results)
    decision_ms = np.asarray(policy.decision_ms)
    median_min_ttc = float(np.median(min_ttc.per_episode))
    metrics = {
        "success_rate": float(table["success"].mean()),
        "episodes": len(table),
        "successes": int(table["success"].sum()),
        **{f"crashes_{kind}": int((table["collision"] == kind).sum()) for kind in COLLISION_KINDS},
        "min_ttc_s": median_min_ttc if np.isfinite(median_min_ttc) else None,  # None: most never closed in
        "decision_ms_p50": float(np.percentile(decision_ms, 50)),
        "decision_ms_p99": float(np.percentile(decision_ms, 99)),
        "decisions": len(decision_ms),
    }
    for family, group in table.groupby("family"):
        metrics[f"success_rate_{family}"] = float(group["success"].mean())
    return metrics, recorder.frame(), frames


MODEL_FREE = ("noop", "brake", "idm", "oracle")  # planner kinds that load no predictors


def _inputs(app: AppConfig) -> None:
    if app.planner.kind not in MODEL_FREE and not app.predictor.source:
        read_manifest(app.predictor.artifact)


def _outputs(app: AppConfig) -> list[tuple[str, Path]]:
    return [("paths.experience_file", Path(app.paths.experience_file).parent)]


def _model(app: AppConfig) -> dict | None:
    if app.planner.kind in MODEL_FREE:
        return None
    return describe_models(app.predictor, app.paths, app.tracking)


def run(cfg: DictConfig) -> dict:
    # offscreen SDL renders real frames without a display and without SDL's XDG_RUNTIME_DIR
    # complaint ("dummy" would give black frames)
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    with stage_run(cfg, extra_params={"planner": cfg.planner.name}, inputs=_inputs, outputs=_outputs, model=_model) as sr:
        app = sr.cfg
        metrics, transitions, frames = evaluate(app, models_dir=(sr.model or {}).get("folder"), record=app.record)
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
        f"decision p50 {m['decision_ms_p50']:.2f} ms, p99 {m['decision_ms_p99']:.2f} ms"
    )


main = main_of("plan_eval", run, _summary, objective="success_rate")

if __name__ == "__main__":
    main()
