"""Training a model-free peer (the `train_peer` stage's work): a stable-baselines3 agent on
`peer.n_envs` seeded training envs (`pipeline.peers.envs`) for `peer.env_steps` env steps, its
learning curve logged as it goes, its policy published as a folder (`pipeline.peers.artifact`).

The learning curve is measured on the training episodes themselves (exploration included, so it
understates the greedy policy): every `peer.curve_every_steps` env steps, the success rate and
mean return of the last `peer.curve_window` finished episodes, logged to MLflow with the env-step
count as the step and written to `learning_curve.csv` in the run folder.
"""

from __future__ import annotations

import logging
import time
from functools import partial
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import DummyVecEnv

from pipeline import components
from pipeline.config import AppConfig, portable_path
from pipeline.io import write_text_atomic
from pipeline.peers.algorithms import algorithm_of, check_arch
from pipeline.peers.artifact import read_manifest, save_policy
from pipeline.peers.envs import TRAINING_SEED_OFFSET, make_env, training_seeds
from pipeline.peers.view import FixedView

log = logging.getLogger(__name__)
CURVE_COLUMNS = ("env_steps", "episodes", "success_rate", "mean_return", "mean_episode_steps")


class LearningCurve(BaseCallback):
    """Collects every finished training episode (success, return, length) and, every `every`
    env steps, one curve point over the last `window` of them (`log(point)` is called with it)."""

    def __init__(self, every: int, window: int, log_point):
        super().__init__()
        self.every, self.window, self.log_point = every, window, log_point
        self.successes: list[bool] = []
        self.returns: list[float] = []
        self.lengths: list[int] = []
        self.points: list[dict] = []
        self._next = every

    def _on_training_start(self) -> None:
        self._return = np.zeros(self.training_env.num_envs)
        self._length = np.zeros(self.training_env.num_envs, dtype=int)

    def _on_step(self) -> bool:
        self._return += self.locals["rewards"]
        self._length += 1
        for k, (done, info) in enumerate(zip(self.locals["dones"], self.locals["infos"])):
            if done:
                self.successes.append(bool(info["success"]))
                self.returns.append(float(self._return[k]))
                self.lengths.append(int(self._length[k]))
                self._return[k], self._length[k] = 0.0, 0
        if self.num_timesteps >= self._next:
            self._next += self.every
            self.add_point()
        return True

    def add_point(self) -> None:
        if not self.successes:
            return
        last = slice(-self.window, None)
        point = {
            "env_steps": int(self.num_timesteps),
            "episodes": len(self.successes),
            "success_rate": float(np.mean(self.successes[last])),
            "mean_return": float(np.mean(self.returns[last])),
            "mean_episode_steps": float(np.mean(self.lengths[last])),
        }
        self.points.append(point)
        self.log_point(point)


def build_model(app: AppConfig):
    """The algorithm on its vectorised, seeded training envs (not trained yet)."""
    peer = app.peer
    view = FixedView(peer.vehicles)
    cost = components.build(peer.cost, "peer.cost") if peer.reward == "ttc" else None
    envs = [
        partial(make_env, app.scenario, view, training_seeds(app.seed, k, peer.n_envs), peer.reward, cost, peer.ttc_weight, peer.ttc_cost_cap)
        for k in range(peer.n_envs)
    ]
    cls = algorithm_of(peer.algorithm).load()
    model = cls("MlpPolicy", DummyVecEnv(envs), policy_kwargs=check_arch(peer.algorithm, peer.policy), seed=app.seed, device="cpu",
                verbose=0, **peer.hyper)  # fmt: skip
    model.set_logger(Logger(folder=None, output_formats=[]))  # SB3's default logger makes a /tmp/SB3-<date> folder per run
    return model, view


def train(app: AppConfig, tracker, run_dir: Path) -> dict:
    """Train, publish the policy, write the curve; returns the run's metrics."""
    torch.set_num_threads(1)  # the envs step in this process too; weights depend on the thread count
    peer = app.peer
    model, view = build_model(app)

    def log_point(point: dict) -> None:
        tracker.log_metrics({f"train_{k}": v for k, v in point.items() if k != "env_steps"}, step=point["env_steps"])

    curve = LearningCurve(peer.curve_every_steps, peer.curve_window, log_point)
    start = time.perf_counter()
    model.learn(total_timesteps=peer.env_steps, callback=curve)
    wall_s = time.perf_counter() - start
    if not curve.points or curve.points[-1]["env_steps"] != model.num_timesteps:
        curve.add_point()  # the end of training is always on the curve
    env_steps = int(model.num_timesteps)
    trained = {
        "env_steps": env_steps,
        "env_steps_budget": peer.env_steps,
        "episodes": len(curve.successes),
        "reward": peer.reward,
        "seed": app.seed,
        "seed_offset": TRAINING_SEED_OFFSET,
        "family": app.scenario.family,
        "speed": float(app.scenario.speed),
        "traffic_vehicles": app.scenario.traffic_vehicles,
        "sensor_noise_pos_m": app.scenario.sensor_noise_pos_m,
        "sensor_noise_vel_mps": app.scenario.sensor_noise_vel_mps,
        "mlflow_run_id": tracker.run_id or "",
    }
    folder = save_policy(model.policy, Path(peer.artifact), algorithm=peer.algorithm, arch=peer.policy, view=view, trained=trained)
    log.info("%s policy (%d env steps, %.0f steps/s) -> %s", peer.algorithm, env_steps, env_steps / wall_s, folder)
    tracker.log_artifacts(folder, "policy")
    csv = write_text_atomic(run_dir / "learning_curve.csv", curve_csv(curve.points))
    tracker.log_artifact(csv)
    figure = save_curve_figure(curve.points, run_dir / "learning_curve.png", f"{peer.algorithm} ({peer.reward} reward), seed {app.seed}")
    tracker.log_artifact(figure, "figures")
    final = curve.points[-1] if curve.points else {}
    return {
        "env_steps": env_steps,
        "env_steps_budget": peer.env_steps,
        "train_episodes": len(curve.successes),
        "train_success_rate_final": final.get("success_rate"),
        "train_mean_return_final": final.get("mean_return"),
        "env_steps_per_s": env_steps / wall_s,
        "train_wall_ms": 1e3 * wall_s,
        "algorithm": peer.algorithm,
        "reward": peer.reward,
        "artifact": portable_path(folder),
        "policy_id": read_manifest(folder)["policy_id"],
        "mlflow_run_id": tracker.run_id or "",
    }


def curve_csv(points: list[dict]) -> str:
    lines = [",".join(CURVE_COLUMNS)] + [",".join(f"{p[c]:.6g}" if isinstance(p[c], float) else str(p[c]) for c in CURVE_COLUMNS) for p in points]
    return "\n".join(lines) + "\n"


def save_curve_figure(points: list[dict], path: Path, title: str) -> Path:
    from pipeline.reporting.figures import plt, save_figure  # matplotlib (Agg) only when a figure is drawn

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot([p["env_steps"] for p in points], [p["success_rate"] for p in points], marker=".")
    ax.set(xlabel="env steps", ylabel="success rate (training episodes)", ylim=(-0.02, 1.02), title=title)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)
