"""warmup_collect: random-action episodes into the warm-up transition buffer (Algorithm 1, #1).

    python -m stages.warmup_collect [episodes=50] [seed=0] [warmup.speeds=[15,20,25]]
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from pipeline.collect import WARMUP_SEED_OFFSET, RandomPolicy, episode_seeds, run_episodes
from pipeline.config import recorded_config
from pipeline.data.buffer import write_buffer
from pipeline.data.recorder import EpisodeRecorder
from pipeline.io import target_parent
from pipeline.stage import main_of, stage_run

log = logging.getLogger(__name__)

def _outputs(app) -> list[tuple[str, Path]]:
    return [("paths.warmup_buffer", target_parent("paths.warmup_buffer", app.paths.warmup_buffer, folder=False))]


def run(cfg: DictConfig) -> dict:
    with stage_run(cfg, outputs=_outputs, publishes=["paths.warmup_buffer"]) as sr:
        app = sr.cfg
        rng = np.random.default_rng(app.seed)
        recorder = EpisodeRecorder()
        results = run_episodes(
            app.scenario,
            RandomPolicy(rng),
            episode_seeds(app.seed, app.episodes, WARMUP_SEED_OFFSET),
            speeds=app.warmup.speeds,
            families=app.warmup.families,
            recorder=recorder,
            desc="warm-up episodes",
        )
        frame = recorder.frame()
        out = write_buffer(frame, sr.targets["paths.warmup_buffer"], config=recorded_config(app, "warmup_collect"))
        log.info("warm-up buffer -> %s (%d episodes, %d rows)", out, len(results), len(frame))
        steps = int(sum(r.steps for r in results))
        return sr.finish(
            {
                "episodes": len(results),
                "transitions_cav": steps,
                "rows": len(frame),
                "random_success_rate": float(np.mean([r.success for r in results])),
                "mean_episode_steps": steps / len(results),
                "buffer": str(out),
            }
        )


main = main_of("warmup_collect", run, lambda m: f"warm-up buffer: {m['buffer']} ({m['transitions_cav']} CAV transitions)")

if __name__ == "__main__":
    main()
