"""train_peer: train a model-free peer (stable-baselines3 PPO, DQN or QR-DQN) on the scenario.

    python -m stages.train_peer [peer=ppo|dqn|qrdqn] [peer.env_steps=100000] [peer.reward=sparse|ttc]
                                [speed=25] [seed=0] [+experiment=hard]

Trains on `peer.n_envs` envs of the configured scenario at `speed`, every episode on its own
training seed (never an evaluation or warm-up seed), for `peer.env_steps` env steps; logs the
learning curve to MLflow; publishes the policy (weights + manifest) to `peer.artifact`, where
plan_eval with `planner=sb3` and the same `peer` keys finds it.
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from pipeline.components import flatten
from pipeline.config import AppConfig
from pipeline.errors import ConfigError
from pipeline.io import target_parent
from pipeline.stage import main_of, stage_run

log = logging.getLogger(__name__)
SCENARIO_PARAMS = ("traffic_vehicles", "sensor_noise_pos_m", "sensor_noise_vel_mps")  # logged beside `family`: which preset


def _inputs(app: AppConfig) -> None:
    from pipeline.peers.algorithms import check_hyper

    if app.peer.seed != app.seed:
        raise ConfigError(f"peer.seed: train_peer trains with the top-level seed ({app.seed}); leave peer.seed at its default")
    check_hyper(app.peer.algorithm, app.peer.hyper)


def _outputs(app: AppConfig) -> list[tuple[str, Path]]:
    return [("peer.artifact", target_parent("peer.artifact", app.peer.artifact, folder=True))]


def run(cfg: DictConfig) -> dict:
    peer_params = flatten({k: v for k, v in cfg.peer.items() if k not in ("artifact", "cost")}, "peer")
    scenario_params = {f"scenario.{k}": cfg.scenario[k] for k in SCENARIO_PARAMS}
    with stage_run(cfg, extra_params={**peer_params, **scenario_params}, inputs=_inputs, outputs=_outputs) as sr:
        from pipeline.peers.training import train

        return sr.finish(train(sr.cfg, sr.tracker, sr.run_dir))


def _summary(m: dict) -> str:
    return (
        f"{m['algorithm']} ({m['reward']} reward): {m['env_steps']} env steps at {m['env_steps_per_s']:.0f} steps/s, "
        f"{m['train_episodes']} episodes, last training success {m['train_success_rate_final']:.0%} -> {m['artifact']}"
    )


main = main_of("train_peer", run, _summary)

if __name__ == "__main__":
    main()
