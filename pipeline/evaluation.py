"""Evaluating a planner: seeded episodes of the scenario, success rate, crash counts by what was
hit, the episodes' minimum TTC, their criticality measures (`pipeline.criticality`) and the
decision-time percentiles (Algorithm 1, #3). A grid family runs one episode per cell
(`grid_cells`). Used by the plan_eval and retrain stages and by the benchmarks."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from pipeline.collect import episode_seeds, results_frame, run_episodes
from pipeline.config import AppConfig
from pipeline.criticality import Criticality, distribution_metrics
from pipeline.data.recorder import EpisodeRecorder
from pipeline.planning.agents import build_planner, needs_models
from pipeline.planning.cost import TTCCost
from pipeline.predictors.artifact import ensemble_expected, load_pair
from pipeline.predictors.source import models_folder
from pipeline.sim.families import FAMILIES, GRID
from pipeline.sim.motion import cav_acceleration_metrics
from pipeline.stats import wilson_interval
from pipeline.episodes import COLLISION_KINDS, EPISODES_FILE  # noqa: F401 - re-exported for the stages


def episode_over(env) -> bool:
    """Whether the step just taken ended the episode (time out or collision): where the
    per-episode trackers below close their episode."""
    return env.steps >= env.max_steps or env.collision is not None


class MinTTC:
    """Tracks each episode's minimum TTC [s] from the CAV to any HDV: true states, no cap,
    until the 3-circle footprints touch (the same measure whatever the planner's cost)."""

    def __init__(self):
        self.ttc = TTCCost(t_safe_s=np.inf, d_s_m=0.0, lam=0.0, edge_margin_m=1.0, circles=3)
        self.per_episode: list[float] = []
        self._current = np.inf

    def on_step(self, env, obs, action) -> None:
        if len(obs) > 1:  # an HDV in sensing range (a grid cell may leave none)
            ttc = self.ttc.vehicle_ttc(obs[0, 0:2], obs[0, 2:4], obs[1:, 0:2], obs[1:, 2:4])
            self._current = min(self._current, float(ttc.min()))
        if episode_over(env):
            self.per_episode.append(self._current)
            self._current = np.inf


SPIN_SIDE_SLIP_RAD = 0.15
"""[rad] a CAV side slip above this means it has lost yaw stability (spun): its body points
away from its course and its footprint sweeps sideways (README, "Loss of yaw stability")."""


class SideSlip:
    """Tracks each episode's peak |side slip| [rad] of the CAV, from its vehicle model's state
    (the body's heading against its course: not in the observations)."""

    def __init__(self):
        self.per_episode: list[float] = []
        self._current = 0.0

    def on_step(self, env, obs, action) -> None:
        self._current = max(self._current, abs(env.vehicle.dynamics.beta))
        if episode_over(env):
            self.per_episode.append(self._current)
            self._current = 0.0

    def metrics(self) -> dict:
        peaks = np.asarray(self.per_episode)
        return {
            "cav_peak_side_slip_rad": float(peaks.max()) if len(peaks) else None,
            "cav_spin_episodes": int((peaks > SPIN_SIDE_SLIP_RAD).sum()),
        }


def grid_cells(scenario) -> list[str] | None:
    """The cells an evaluation of a grid family runs (the selected one, else every cell, one
    episode each); None for a stochastic family or `mixed`."""
    family = FAMILIES.get(scenario.family)
    if family is None or family.params.KIND != GRID:
        return None
    return list(scenario.family_params(scenario.family).cell_ids())


def episode_records(table, criticality: list[dict], min_ttc: list[float], scenario, cells: list[str] | None) -> list[dict]:
    """One dict per episode: seed, family, speed, cell (grid families; else empty), success, what
    was hit, steps, the road's friction, `must_avoid` (the regulation's rule for the cell, if it
    has one) and the cell's values, the episode's criticality measures and its minimum TTC on the
    cost's 3-circle geometry."""
    rows = []
    for k, r in enumerate(table.itertuples(index=False)):
        row = {"seed": int(r.seed), "family": r.family, "speed": float(r.speed), "cell": cells[k] if cells else "",
               "success": bool(r.success), "collision": r.collision, "steps": int(r.steps),
               "friction_coefficient": scenario.friction_coefficient}  # fmt: skip
        if cells:
            params = scenario.family_params(r.family)
            cell = params.cell_of(cells[k])
            rule = params.must_avoid(cell.values, scenario)
            row["must_avoid"] = "" if rule is None else bool(rule)
            row.update({f"cell.{name}": value for name, value in cell.values.items()})
        rows.append({**row, **criticality[k], "ttc_cost_min_s": min_ttc[k]})
    return rows


def evaluate(
    app: AppConfig,
    *,
    models_dir: str | None = None,
    record: bool = False,
    progress: bool | None = None,
    outcomes: list | None = None,
    episode_rows: list | None = None,
    first_episode: int = 0,
):
    """Run the evaluation episodes (a grid family: one per cell, whatever `app.episodes`);
    returns (metrics, transitions frame, rgb frames). `outcomes`, if given, receives one (seed,
    success) per episode, in seed order (for paired comparisons of planners on the same seeds);
    `episode_rows` one dict per episode (`episode_records`). `first_episode`: start at that
    episode of the seed's sequence (a share of a run's episodes, for parallel workers)."""
    torch.set_num_threads(1)  # batches of a few dozen sequences: threads cost more than they give
    rng = np.random.default_rng(app.seed)

    def load_models():
        folder = models_dir or models_folder(app.predictor, app.paths, app.tracking)
        return load_pair(folder, window=app.window, kind=app.predictor.kind, ensemble=ensemble_expected(app.predictor))

    policy = build_planner(app.planner, rng=rng, window=app.window, scenario=app.scenario, load_models=load_models)
    recorder = EpisodeRecorder()
    min_ttc, side_slip, criticality = MinTTC(), SideSlip(), Criticality()
    frames: list[np.ndarray] = []

    def on_step(env, obs, action):
        first_episode = len(min_ttc.per_episode) == 0
        min_ttc.on_step(env, obs, action)
        side_slip.on_step(env, obs, action)
        criticality.on_step(env, obs, action)
        if record and first_episode:  # up to and including the crash frame
            frames.append(env.render())

    render_mode = "rgb_array" if record else None
    cells = grid_cells(app.scenario)
    results = run_episodes(
        app.scenario,
        policy,
        episode_seeds(app.seed, len(cells) if cells else app.episodes, offset=first_episode),
        recorder=recorder,
        on_step=on_step,
        progress=progress,
        desc=f"{app.planner['name']} v={app.speed} n={app.n} h={app.h}",
        render_mode=render_mode,
        configs=[{app.scenario.family: {"cell": cell}} for cell in cells] if cells else None,
    )
    table = results_frame(results)
    if outcomes is not None:
        outcomes.extend(zip(table["seed"].astype(int), table["success"].astype(bool)))
    if episode_rows is not None:
        episode_rows.extend(episode_records(table, criticality.per_episode, min_ttc.per_episode, app.scenario, cells))
    metrics = run_metrics(table, policy, min_ttc, side_slip)
    metrics.update(cav_acceleration_metrics(recorder.frame(), app.scenario.friction_coefficient))
    metrics.update(distribution_metrics(criticality.per_episode))
    if cells:
        metrics["grid_cells"] = len(cells)
    return metrics, recorder.frame(), frames


def run_metrics(table, policy, min_ttc: MinTTC, side_slip: SideSlip) -> dict:
    """A run's metrics from its episodes (`results_frame`), the policy's decision times and model
    evaluations, and the per-episode trackers."""
    decision_ms = np.asarray(policy.decision_ms)
    median_min_ttc = float(np.median(min_ttc.per_episode))
    successes = int(table["success"].sum())
    ci_low, ci_high = wilson_interval(successes, len(table))
    metrics = {
        "success_rate": float(table["success"].mean()),
        "success_ci_low": ci_low,  # Wilson 95% interval of the success rate
        "success_ci_high": ci_high,
        "episodes": len(table),
        "successes": successes,
        **{f"crashes_{kind}": int((table["collision"] == kind).sum()) for kind in COLLISION_KINDS},
        "min_ttc_s": median_min_ttc if np.isfinite(median_min_ttc) else None,  # None: most never closed in
        "decision_ms_p50": float(np.percentile(decision_ms, 50)),
        "decision_ms_p99": float(np.percentile(decision_ms, 99)),
        "decisions": len(decision_ms),
    }
    evaluations = getattr(policy, "model_evaluations", None)
    if evaluations:  # an MPC planner: members x particles x sequences x steps, per decision
        metrics["model_evaluations_per_decision"] = float(np.mean(evaluations))
    metrics.update(side_slip.metrics())
    for family, group in table.groupby("family"):
        metrics[f"success_rate_{family}"] = float(group["success"].mean())
    return metrics


def uses_models(app: AppConfig) -> bool:
    """Whether evaluating this planner loads the predictor pair."""
    return needs_models(app.planner)


def success_before_after(app: AppConfig, before_dir: str, after_dir: str, episodes: int) -> dict:
    """Success of the configured planner with the pair in `before_dir` and with the one in
    `after_dir`, on the same `episodes` seeds (retraining's effect); 0 episodes: not measured."""
    if episodes == 0:
        return {"success_rate_before": None, "success_rate_after": None, "success_rate_change": None}
    cfg = dataclasses.replace(app, episodes=episodes)
    before, _, _ = evaluate(cfg, models_dir=str(before_dir))
    after, _, _ = evaluate(cfg, models_dir=str(after_dir))
    return {
        "success_rate_before": before["success_rate"],
        "success_rate_after": after["success_rate"],
        "success_rate_change": after["success_rate"] - before["success_rate"],
    }


def drives_saved_policy(app: AppConfig) -> bool:
    """Whether this planner drives with a saved model-free policy (`planner=sb3`)."""
    return app.planner.get("_target_") == "pipeline.peers.policy.SB3Policy"
