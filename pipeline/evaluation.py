"""Evaluating a planner: seeded episodes of the scenario, success rate, crash counts by what was
hit, the episodes' minimum TTC, their criticality measures (`pipeline.criticality`) and the
decision-time percentiles (Algorithm 1, #3). A grid family runs one episode per cell
(`grid_cells`). Used by the plan_eval and retrain stages and by the benchmarks."""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np
import pandas as pd
import torch
from tqdm.auto import tqdm

from pipeline.collect import SEEDS_PER_BASE, episode_seeds, results_frame, run_episodes
from pipeline.config import AppConfig
from pipeline.criticality import Criticality, distribution_metrics
from pipeline.data.buffer import renumbered
from pipeline.data.recorder import EpisodeRecorder
from pipeline.planning.agents import build_planner, needs_models
from pipeline.planning.cost import TTCCost
from pipeline.predictors.artifact import ArtifactError, ensemble_expected, load_pair, read_manifest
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


def side_slip_metrics(peaks: list[float]) -> dict:
    """A run's peak |side slip| [rad] of the CAV and its number of episodes that spun, from the
    episodes' peaks (`SideSlip.per_episode`)."""
    peaks = np.asarray(peaks)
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


PLANNER_STREAM = 1
"""An episode's planner draws come from the stream (episode seed, PLANNER_STREAM); the
environment's own come from the seed alone."""


def reseed(rng: np.random.Generator, seed: int) -> None:
    """Set `rng` (the one generator a planner's components share) to episode `seed`'s own
    stream, in place: an episode's decisions then depend on its seed only, not on the episodes
    run before it in the same process, so a run split across processes gives the same episodes."""
    rng.bit_generator.state = np.random.default_rng([int(seed), PLANNER_STREAM]).bit_generator.state


def cell_seeds(seed: int, cells: list[str]) -> np.ndarray:
    """Reset seeds of grid cells, from each cell's id: a cell run alone
    (`scenario.<family>.cell=<id>`) is then the episode it is inside its whole grid, planner
    draws included, whatever the grid's other cells."""
    return np.array([seed * SEEDS_PER_BASE + zlib.crc32(cell.encode()) % SEEDS_PER_BASE for cell in cells], dtype=np.int64)


@dataclasses.dataclass
class Share:
    """What consecutive episodes of a run produced in one process (`run_share`)."""

    results: list
    transitions: pd.DataFrame
    decision_ms: list[float]
    model_evaluations: list[int]
    min_ttc: list[float]
    side_slip: list[float]
    criticality: list[dict]
    frames: list[np.ndarray]


def run_share(app: AppConfig, models_dir: str | None, first: int, count: int, *, record: bool = False,
              progress: bool | None = None, pair_id: str | None = None) -> Share:  # fmt: skip
    """Episodes first .. first + count - 1 of the run `app` (a grid family: those cells), with
    a planner of their own; `record`: the frames of the share's first episode. `pair_id`: the
    pair the run was started with; a folder that holds another pair by the time this share
    loads it (replaced by a training run meanwhile) is refused, so one run never mixes two."""
    torch.set_num_threads(1)  # batches of a few dozen sequences: threads cost more than they give
    rng = np.random.default_rng(app.seed)

    def load_models():
        folder = models_dir or models_folder(app.predictor, app.paths, app.tracking)
        pair = load_pair(folder, window=app.window, kind=app.predictor.kind, ensemble=ensemble_expected(app.predictor))
        if pair_id is not None and pair[0].meta.get("pair_id") != pair_id:
            raise ArtifactError(f"{folder}: holds pair {pair[0].meta.get('pair_id')!r}, not the pair {pair_id!r} this run "
                                "started with (replaced while it ran); run it again")  # fmt: skip
        return pair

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

    cells = grid_cells(app.scenario)
    results = run_episodes(
        app.scenario,
        policy,
        cell_seeds(app.seed, cells[first : first + count]) if cells else episode_seeds(app.seed, count, offset=first),
        recorder=recorder,
        on_step=on_step,
        progress=progress,
        desc=f"{app.planner['name']} v={app.speed} n={app.n} h={app.h}",
        render_mode="rgb_array" if record else None,
        configs=[{app.scenario.family: {"cell": cell}} for cell in cells[first : first + count]] if cells else None,
        reseed=lambda seed: reseed(rng, seed),
    )
    return Share(results, recorder.frame(), list(policy.decision_ms), list(getattr(policy, "model_evaluations", None) or []),
                 min_ttc.per_episode, side_slip.per_episode, criticality.per_episode, frames)  # fmt: skip


SHARES_PER_PROCESS = 16


def shares_of(total: int, jobs: int) -> list[tuple[int, int]]:
    """(first, count) of consecutive shares of `total` episodes for `jobs` processes: up to
    SHARES_PER_PROCESS a process, so that the progress bar moves and no process waits long for
    the last share at the end."""
    pieces = min(total, SHARES_PER_PROCESS * jobs) if jobs > 1 else 1
    bounds = [round(i * total / pieces) for i in range(pieces + 1)]
    return [(a, b - a) for a, b in zip(bounds, bounds[1:]) if b > a]


def evaluate(
    app: AppConfig,
    *,
    models_dir: str | None = None,
    record: bool = False,
    progress: bool | None = None,
    outcomes: list | None = None,
    episode_rows: list | None = None,
    first_episode: int = 0,
    jobs: int = 1,
    pair_id: str | None = None,
):
    """Run the evaluation episodes (a grid family: one per cell, whatever `app.episodes`);
    returns (metrics, transitions frame, rgb frames). `outcomes`, if given, receives one (seed,
    success) per episode, in seed order (for paired comparisons of planners on the same seeds);
    `episode_rows` one dict per episode (`episode_records`). `first_episode`: start at that
    episode of the seed's sequence (a share of a run's episodes, for parallel workers).
    `jobs`: processes sharing the episodes; every episode's outcome is the same whatever it is.
    `pair_id`: the pair every share must load (default: the one in the folder now)."""
    cells = grid_cells(app.scenario)
    total = len(cells) if cells else app.episodes
    shares = [(first_episode + first, count) for first, count in shares_of(total, max(1, min(jobs, total)))]
    if uses_models(app):
        if models_dir is None:  # fetched once (a tracking run's pair), not per share
            models_dir = str(models_folder(app.predictor, app.paths, app.tracking))
        pair_id = pair_id or read_manifest(models_dir).get("pair_id")
    if len(shares) == 1:
        done = [run_share(app, models_dir, *shares[0], record=record, progress=progress, pair_id=pair_id)]
    else:
        done = _parallel(app, models_dir, shares, jobs, record, progress, pair_id)
    table = results_frame([r for share in done for r in share.results])
    per_episode = [c for share in done for c in share.criticality]
    min_ttc = [t for share in done for t in share.min_ttc]
    if outcomes is not None:
        outcomes.extend(zip(table["seed"].astype(int), table["success"].astype(bool)))
    if episode_rows is not None:
        rows_cells = cells[first_episode : first_episode + total] if cells else None
        episode_rows.extend(episode_records(table, per_episode, min_ttc, app.scenario, rows_cells))
    transitions = renumbered([share.transitions for share in done])
    metrics = run_metrics(
        table,
        decision_ms=[t for share in done for t in share.decision_ms],
        model_evaluations=[e for share in done for e in share.model_evaluations],
        min_ttc=min_ttc,
        side_slip=[s for share in done for s in share.side_slip],
    )
    metrics.update(cav_acceleration_metrics(transitions, app.scenario.friction_coefficient))
    metrics.update(distribution_metrics(per_episode))
    if cells:
        metrics["grid_cells"] = len(cells)
    return metrics, transitions, done[0].frames


def _parallel(app: AppConfig, models_dir, shares: list[tuple[int, int]], jobs: int, record: bool, progress,
              pair_id: str | None) -> list[Share]:  # fmt: skip
    """`run_share` of each share on `jobs` processes, in order, with one progress bar of episodes."""
    from joblib import Parallel, delayed

    calls = (delayed(run_share)(app, models_dir, first, count, record=record and k == 0, progress=False, pair_id=pair_id)
             for k, (first, count) in enumerate(shares))  # fmt: skip
    total = sum(count for _, count in shares)
    done = []
    with tqdm(total=total, desc=f"{app.planner['name']} v={app.speed} n={app.n} h={app.h} ({jobs} processes)",
              disable=(not progress) if progress is not None else None) as bar:  # fmt: skip
        for share in Parallel(n_jobs=jobs, return_as="generator")(calls):
            done.append(share)
            bar.update(len(share.results))
    return done


def run_metrics(table, *, decision_ms: list[float], model_evaluations: list[int], min_ttc: list[float], side_slip: list[float]) -> dict:
    """A run's metrics from its episodes (`results_frame`), the planner's decision times and model
    evaluations, and the per-episode minimum TTC and peak side slip."""
    decision_ms = np.asarray(decision_ms)
    median_min_ttc = float(np.median(min_ttc))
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
    if model_evaluations:  # an MPC planner: members x particles x sequences x steps, per decision
        metrics["model_evaluations_per_decision"] = float(np.mean(model_evaluations))
    metrics.update(side_slip_metrics(side_slip))
    for family, group in table.groupby("family"):
        metrics[f"success_rate_{family}"] = float(group["success"].mean())
    return metrics


def uses_models(app: AppConfig) -> bool:
    """Whether evaluating this planner loads the predictor pair."""
    return needs_models(app.planner)


def success_before_after(app: AppConfig, before_dir: str, after_dir: str, episodes: int, *,
                         before_pair_id: str | None = None) -> dict:  # fmt: skip
    """Success of the configured planner with the pair in `before_dir` and with the one in
    `after_dir`, on the same `episodes` seeds (retraining's effect); 0 episodes: not measured.
    `before_pair_id`: the pair the run started from (a `before_dir` republished since is refused)."""
    if episodes == 0:
        return {"success_rate_before": None, "success_rate_after": None, "success_rate_change": None}
    cfg = dataclasses.replace(app, episodes=episodes)
    before, _, _ = evaluate(cfg, models_dir=str(before_dir), pair_id=before_pair_id)
    after, _, _ = evaluate(cfg, models_dir=str(after_dir))
    return {
        "success_rate_before": before["success_rate"],
        "success_rate_after": after["success_rate"],
        "success_rate_change": after["success_rate"] - before["success_rate"],
    }


def drives_saved_policy(app: AppConfig) -> bool:
    """Whether this planner drives with a saved model-free policy (`planner=sb3`)."""
    return app.planner.get("_target_") == "pipeline.peers.policy.SB3Policy"
