"""Success against experience: the model-free peers and the model-based pipeline on one axis,
read from tracked runs only (`benchmarks/peers.py` writes the page and the figure).

Sources:
- `train_peer` runs (MLflow, FINISHED): algorithm, reward, budget, training seed, the env steps
  actually taken (PPO rounds a budget up to whole rollouts), the training rate, the policy id.
- `plan_eval` runs with `planner=sb3` (FINISHED): the policy id they drove with, and through
  their `run_info.json` artifact the experience buffer of their episodes, which gives each
  episode's seed, family and outcome (for paired tests) and the scenario that ran (the preset).
- the main job (`bash scripts/main.sh`, its `dvc.yaml` and `outputs/dvc/<stage>/metrics.json`):
  its env steps are every transition its final model learned from, the warm-up's
  (`transitions_cav`) plus the CAV transitions its retrain rounds collected (the buffers in
  the retrain stage's experience folder) and the decisions of any plan_eval stage whose
  experience a retrain stage merged; its final model is the last retrain stage's output, found in `plan_eval` runs
  by its pair id.

A policy or pair evaluated under another protocol (speed, evaluation seed, episode count) than
the one asked for is left out, and so is an evaluation of a policy whose training run is gone.
"""

from __future__ import annotations

import json
import tempfile
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from omegaconf import OmegaConf

from pipeline import aggregate
from pipeline.data.buffer import buffer_config, read_buffer
from pipeline.stats import mcnemar_exact, paired_counts, wilson_interval

REPO_ROOT = Path(__file__).resolve().parents[2]
PRESET_KEYS = ("family", "traffic_vehicles", "sensor_noise_pos_m", "sensor_noise_vel_mps")
MODEL_BASED = "model-based"


class PeerReportError(RuntimeError):
    """The tracked runs or the main job cannot give what the report needs; says what to run."""


def preset_of(scenario: dict) -> str:
    """`mixed` (the default scenario), `hard` (conf/experiment/hard.yaml) or the keys that differ."""
    hard = OmegaConf.to_container(OmegaConf.load(REPO_ROOT / "conf" / "experiment" / "hard.yaml"))["scenario"]
    values = {k: scenario.get(k) for k in PRESET_KEYS}
    if all(float(values[k] or 0) == 0 for k in PRESET_KEYS[1:]) and values["family"] == "mixed":
        return "mixed"
    if all(values[k] == hard.get(k, 0) for k in PRESET_KEYS):
        return "hard"
    return " ".join(f"{k}={v}" for k, v in values.items())


@dataclass
class Evaluation:
    """One plan_eval run: its protocol and each episode's outcome, by reset seed."""

    run_id: str
    speed: float
    seed: int
    episodes: int
    preset: str
    success: dict[int, bool]  # reset seed -> success
    family: dict[int, str]  # reset seed -> family
    model_id: str  # the policy id or the predictor pair id it drove with
    collision: dict[int, str] = field(default_factory=dict)  # reset seed -> what the CAV hit ("" if nothing)

    @property
    def successes(self) -> int:
        return int(sum(self.success.values()))

    def rate(self) -> float:
        return self.successes / len(self.success)

    def crashes(self) -> dict[str, int]:
        """Collisions by what was hit, most frequent first."""
        kinds = pd.Series([c for c in self.collision.values() if c]).value_counts()
        return {str(k): int(v) for k, v in kinds.items()}

    def family_rates(self) -> dict[str, float]:
        by: dict[str, list[bool]] = defaultdict(list)
        for s, ok in self.success.items():
            by[self.family[s]].append(ok)
        return {f: float(np.mean(v)) for f, v in sorted(by.items())}


@dataclass
class Agent:
    """A trained model-free policy (one training run), or the model-based pipeline's final model."""

    name: str  # e.g. `ppo/sparse`, or MODEL_BASED
    budget: int  # the configured budget [env steps] (the model-based: its env steps)
    env_steps: int  # env steps it learned from
    seed: int  # training seed
    preset: str
    model_id: str
    run_id: str = ""
    steps_per_s: float | None = None
    wall_s: float | None = None
    evaluation: Evaluation | None = None
    parts: dict = field(default_factory=dict)  # the model-based: where its env steps come from


# --- reading ---------------------------------------------------------------------------------


def finished_runs(client, stage: str) -> list:
    ids = [e.experiment_id for e in client.search_experiments()]
    runs, token = [], None
    while ids:
        page = client.search_runs(ids, filter_string=f"tags.stage = '{stage}' and attributes.status = 'FINISHED'", max_results=1000, page_token=token)
        runs.extend(page)
        token = page.token
        if not token:
            break
    return runs


def run_info(client, run_id: str) -> dict:
    import mlflow.artifacts

    with tempfile.TemporaryDirectory() as tmp:
        try:
            path = mlflow.artifacts.download_artifacts(run_id=run_id, artifact_path="run_info.json", dst_path=tmp, tracking_uri=client.tracking_uri)
        except Exception:  # noqa: BLE001 - a run without the artifact (an older or broken run)
            return {}
        return json.loads(Path(path).read_text())


def episode_outcomes(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per episode of a transition buffer: seed, family, success (no collision) and
    collision (what the CAV hit, "" if nothing)."""
    hits = frame[frame["collision"] != ""].groupby("episode")["collision"].first()
    out = frame.drop_duplicates("episode").set_index("episode")[["seed", "family"]].copy()
    out["collision"] = hits.reindex(out.index).fillna("").astype(str)
    out["success"] = out["collision"] == ""
    return out.reset_index(drop=True)[["seed", "family", "success", "collision"]]


def evaluation_from(run, info: dict, model_id: str) -> Evaluation | None:
    """The Evaluation of a plan_eval run, from the experience buffer its run_info names."""
    path = info.get("experience")
    if not path or not Path(path).is_file():
        return None
    table = episode_outcomes(read_buffer(path, made_by="plan_eval"))
    params = run.data.params
    return Evaluation(
        run_id=run.info.run_id,
        speed=float(params["speed"]),
        seed=int(params["seed"]),
        episodes=int(params["episodes"]),
        preset=preset_of(buffer_config(path).get("scenario", {})),
        success={int(s): bool(ok) for s, ok in zip(table["seed"], table["success"])},
        family={int(s): str(f) for s, f in zip(table["seed"], table["family"])},
        model_id=model_id,
        collision={int(s): str(c) for s, c in zip(table["seed"], table["collision"])},
    )


def peer_agents(client) -> list[Agent]:
    """Every finished train_peer run, as an Agent (not evaluated yet): one per preset, agent,
    budget and training seed, the newest run's (a seed trained again replaces the older run)."""
    agents: dict[tuple, Agent] = {}
    for run in sorted(finished_runs(client, "train_peer"), key=lambda r: r.info.start_time):
        p, m = run.data.params, run.data.metrics
        info = run_info(client, run.info.run_id)
        if "policy_id" not in info:
            continue
        scenario = {"family": p.get("family"), **{k: float(p.get(f"scenario.{k}", 0)) for k in PRESET_KEYS[1:]}}
        agent = Agent(
            name=f"{p['peer.algorithm']}/{p['peer.reward']}",
            budget=int(p["peer.env_steps"]),
            env_steps=int(m["env_steps"]),
            seed=int(p["seed"]),
            preset=preset_of(scenario),
            model_id=info["policy_id"],
            run_id=run.info.run_id,
            steps_per_s=m.get("env_steps_per_s"),
            wall_s=m["train_wall_ms"] / 1e3 if "train_wall_ms" in m else None,
        )  # fmt: skip
        agents[(agent.preset, agent.name, agent.budget, agent.seed)] = agent
    return list(agents.values())


def evaluations(client, protocol: dict, key: str) -> dict[str, Evaluation]:
    """model id (param `model.<key>`) -> its newest plan_eval Evaluation under `protocol`
    ({speed, seed, episodes})."""
    found: dict[str, tuple[int, Evaluation]] = {}
    for run in finished_runs(client, "plan_eval"):
        model_id = run.data.params.get(f"model.{key}")
        if not model_id or not _matches(run.data.params, protocol):
            continue
        if model_id in found and found[model_id][0] >= run.info.start_time:
            continue
        ev = evaluation_from(run, run_info(client, run.info.run_id), model_id)
        if ev is not None and len(ev.success) == protocol["episodes"]:
            found[model_id] = (run.info.start_time, ev)
    return {k: ev for k, (_, ev) in found.items()}


def _matches(params: dict, protocol: dict) -> bool:
    try:
        return (float(params["speed"]), int(params["seed"]), int(params["episodes"])) == (
            float(protocol["speed"]), int(protocol["seed"]), int(protocol["episodes"]))  # fmt: skip
    except (KeyError, ValueError):
        return False


# --- the main job ----------------------------------------------------------------------------


def _metrics_paths(stage: dict) -> list[str]:
    return [next(iter(m)) if isinstance(m, dict) else m for m in stage.get("metrics", [])]


def _runs(stage: dict, name: str) -> bool:
    return f"stages.{name} " in f"{stage.get('cmd', '')} "


def main_job(root: Path) -> Agent:
    """The model-based pipeline of the main job at `root` (its dvc.yaml and DVC metrics)."""
    root = Path(root)
    dvc_file = root / "dvc.yaml"
    if not dvc_file.is_file():
        raise PeerReportError(f"{dvc_file}: missing; --main-job must be a checkout holding the main job's dvc.yaml")
    stages = yaml.safe_load(dvc_file.read_text())["stages"]

    def metrics_of(name: str) -> dict:
        paths = _metrics_paths(stages[name])
        path = root / paths[0] if paths else None
        if path is None or not path.is_file():
            raise PeerReportError(f"{path or name}: no metrics of the main job's `{name}` stage; run `bash scripts/main.sh` in {root}")
        return json.loads(path.read_text())

    warmups = [n for n, s in stages.items() if _runs(s, "warmup_collect")]
    retrains = [n for n, s in stages.items() if _runs(s, "retrain")]
    if not warmups or not retrains:
        raise PeerReportError(f"{dvc_file}: expected a warmup_collect and a retrain stage, found {list(stages)}")
    producers = {out: n for n, s in stages.items() for out in _outs(s)}
    experience = sorted({producers[d] for r in retrains for d in stages[r].get("deps", [])
                         if str(d).endswith(".parquet") and d in producers and producers[d] not in warmups})  # fmt: skip
    warm = sum(int(metrics_of(n)["transitions_cav"]) for n in warmups)
    decisions = {n: int(metrics_of(n)["decisions"]) for n in experience}
    final_stage = retrains[-1]
    collected = {f"{r} rounds": _collected(root, stages[r]) for r in retrains}
    collected = {k: v for k, v in collected.items() if v[1]}
    retrained = metrics_of(final_stage)
    episodes = sum(int(metrics_of(n)["episodes"]) for n in warmups) + sum(int(metrics_of(n)["episodes"]) for n in experience)
    episodes += sum(e for _, e in collected.values())
    if int(retrained["merged_episodes"]) != episodes:
        raise PeerReportError(
            f"the main job's {final_stage} merged {retrained['merged_episodes']} episodes, but its warm-up and experience "
            f"({warmups + experience + list(collected)}) hold {episodes}: its env steps cannot be counted from dvc.yaml"
        )
    steps = {**decisions, **{k: t for k, (t, _) in collected.items()}}
    folders = [root / o for o in _outs(stages[final_stage]) if (root / o / "manifest.json").is_file()]
    if not folders:
        raise PeerReportError(f"{final_stage}: none of its outputs {_outs(stages[final_stage])} holds a model; run `bash scripts/main.sh` in {root}")
    folder = folders[0]
    manifest = json.loads((folder / "manifest.json").read_text())
    return Agent(
        name=MODEL_BASED, budget=warm + sum(steps.values()), env_steps=warm + sum(steps.values()), seed=0,
        preset=_warmup_preset(root, [stages[n] for n in warmups]), model_id=manifest["pair_id"],
        parts={"warmup": warm, **steps, "folder": str(folder), "kind": manifest["kind"]},
    )  # fmt: skip


def _outs(stage: dict) -> list[str]:
    """A dvc.yaml stage's output paths (`- path` or `- path: {options}`)."""
    return [o if isinstance(o, str) else next(iter(o)) for o in stage.get("outs", [])]


def _collected(root: Path, stage: dict) -> tuple[int, int]:
    """(CAV transitions, episodes) in the experience buffers a retrain stage's rounds collected:
    the parquet files of its output folders that are not a model (no manifest.json)."""
    folders = [root / o for o in _outs(stage) if (root / o).is_dir()]
    files = sorted(f for d in folders if not (d / "manifest.json").is_file() for f in d.glob("*.parquet"))
    transitions = episodes = 0
    for f in files:
        frame = read_buffer(f)
        cav = frame[frame["role"] == "cav"]
        transitions += int((cav["action"] >= 0).sum())  # a step's row after an action (not the first observation)
        episodes += int(frame["episode"].nunique())
    return transitions, episodes


def _warmup_preset(root: Path, warmups: list[dict]) -> str:
    """The preset the main job ran, from the scenario recorded in its warm-up buffer."""
    buffers = [root / o for s in warmups for o in _outs(s) if o.endswith(".parquet")]
    if not buffers or not buffers[0].is_file():
        raise PeerReportError(f"{buffers[0] if buffers else root}: the main job's warm-up buffer is missing; run `bash scripts/main.sh` in {root}")
    return preset_of(buffer_config(buffers[0]).get("scenario", {}))


# --- assembling ------------------------------------------------------------------------------


def attach(agents: list[Agent], evaluated: dict[str, Evaluation]) -> list[Agent]:
    """Agents with their evaluation (by model id), those without one dropped."""
    out = []
    for a in agents:
        ev = evaluated.get(a.model_id)
        if ev is not None and (a.name == MODEL_BASED or ev.preset == a.preset):
            a.evaluation = ev
            out.append(a)
    return out


def groups(agents: list[Agent]) -> dict[tuple, list[Agent]]:
    """(preset, name, budget) -> its agents (training seeds), sorted."""
    out: dict[tuple, list[Agent]] = defaultdict(list)
    for a in sorted(agents, key=lambda a: (a.preset, a.name, a.budget, a.seed)):
        out[(a.preset, a.name, a.budget)].append(a)
    return dict(out)


def family_scores(agents: list[Agent]) -> np.ndarray:
    """(runs, families) success rates of a group's agents (families in sorted order)."""
    families = sorted({f for a in agents for f in a.evaluation.family.values()})
    return np.array([[a.evaluation.family_rates().get(f, np.nan) for f in families] for a in agents])


def paired(a: Evaluation, b: Evaluation) -> dict:
    """a against b on the same episodes: discordant counts and the exact McNemar p."""
    if set(a.success) != set(b.success):
        raise PeerReportError(f"runs {a.run_id} and {b.run_id} did not run the same episodes")
    seeds = sorted(a.success)
    only_a, only_b = paired_counts([a.success[s] for s in seeds], [b.success[s] for s in seeds])
    return {"only_a": only_a, "only_b": only_b, "p": mcnemar_exact(only_a, only_b), "points": 100.0 * (only_a - only_b) / len(seeds)}


def group_row(key: tuple, agents: list[Agent], rng: np.random.Generator) -> dict:
    """One table row: per-seed success, pooled success (Wilson), IQM over seeds x families."""
    pooled = sum(a.evaluation.successes for a in agents)
    n = sum(len(a.evaluation.success) for a in agents)
    low, high = wilson_interval(pooled, n)
    iqm, iqm_low, iqm_high = aggregate.stratified_bootstrap(family_scores(agents), aggregate.iqm, rng)
    rates = [a.steps_per_s for a in agents if a.steps_per_s]
    return {
        "preset": key[0], "agent": key[1], "budget": key[2], "seeds": [a.seed for a in agents],
        "env_steps": float(np.mean([a.env_steps for a in agents])), "per_seed": [a.evaluation.rate() for a in agents],
        "success": pooled / n, "ci_low": low, "ci_high": high, "episodes": n,
        "iqm": iqm, "iqm_low": iqm_low, "iqm_high": iqm_high,
        "steps_per_s": float(np.mean(rates)) if rates else None,
        "wall_min": float(np.mean([a.wall_s for a in agents if a.wall_s])) / 60 if rates else None,
    }  # fmt: skip


def target(model_based: Agent, peers: list[Agent], factor: float = 100.0) -> dict:
    """The model-based final model against every peer trained with at most `factor` times its
    env steps, on the same episodes; `best` is the peer with the most successes among them;
    `beyond` pairs the peers of the same preset trained with more (outside the target, for reference)."""
    limit = factor * model_based.env_steps
    same = [a for a in peers if a.preset == model_based.preset]
    rows = [{"agent": a, **paired(model_based.evaluation, a.evaluation)} for a in same if a.env_steps <= limit]
    beyond = [{"agent": a, **paired(model_based.evaluation, a.evaluation)} for a in same if a.env_steps > limit]
    best = max(rows, key=lambda r: (r["agent"].evaluation.successes, -r["agent"].env_steps), default=None)
    return {"factor": factor, "limit": limit, "rows": rows, "best": best, "beyond": beyond}


def crossover(rows: list[dict], reference_rate: float) -> dict[tuple, dict]:
    """(preset, agent) -> the budgets around where its pooled success passes `reference_rate`:
    `below` (the largest budget at or under it), `above` (the smallest over it) and `env_steps`,
    the crossing interpolated linearly in log env steps (None where it never crosses)."""
    out = {}
    by: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        by[(r["preset"], r["agent"])].append(r)
    for key, rs in by.items():
        rs = sorted(rs, key=lambda r: r["env_steps"])
        above = next((i for i, r in enumerate(rs) if r["success"] > reference_rate), None)
        at = None
        if above is not None and above > 0:
            lo, hi = rs[above - 1], rs[above]
            t = (reference_rate - lo["success"]) / (hi["success"] - lo["success"])
            at = float(np.exp(np.log(lo["env_steps"]) + t * (np.log(hi["env_steps"]) - np.log(lo["env_steps"]))))
        out[key] = {
            "below": rs[above - 1] if above else (rs[-1] if above is None else None),
            "above": rs[above] if above is not None else None,
            "env_steps": at,
        }
    return out


def improvement(model_based: Agent, grouped: dict[tuple, list[Agent]], rng: np.random.Generator) -> list[dict]:
    """P(model-based > group) over families, with its stratified-bootstrap interval, per group."""
    mb = family_scores([model_based])
    out = []
    for key, agents in grouped.items():
        if key[0] != model_based.preset:
            continue
        point, low, high = aggregate.probability_of_improvement_interval(mb, family_scores(agents), rng)
        out.append({"preset": key[0], "agent": key[1], "budget": key[2], "p": point, "low": low, "high": high})
    return out


PROFILE_TAUS = np.linspace(0.0, 1.0, 41)


def success_figure(rows: list[dict], agents: dict[tuple, list[Agent]], model_based: list[Agent], path: Path) -> Path:
    """Success vs env steps (log axis), one panel per preset: each training seed's success
    with its Wilson 95% interval, a line through the seeds' pooled success, the model-based point."""
    from pipeline.reporting.figures import plt, save_figure  # matplotlib (Agg) only when a figure is drawn

    presets = sorted({r["preset"] for r in rows} | {a.preset for a in model_based})
    fig, axes = plt.subplots(1, len(presets), figsize=(6.4 * len(presets), 4.6), squeeze=False, sharey=True)
    names = sorted({r["agent"] for r in rows})
    colours = dict(zip(names, plt.cm.tab10.colors))
    for ax, preset in zip(axes[0], presets):
        for name in names:
            rs = sorted((r for r in rows if r["preset"] == preset and r["agent"] == name), key=lambda r: r["env_steps"])
            if not rs:
                continue
            ax.plot([r["env_steps"] for r in rs], [r["success"] for r in rs], "-", color=colours[name], label=name)
            for r in rs:
                for a in agents[(preset, name, r["budget"])]:
                    lo, hi = wilson_interval(a.evaluation.successes, len(a.evaluation.success))
                    x = a.env_steps * (1 + 0.04 * (a.seed - 1))
                    ax.errorbar(x, a.evaluation.rate(), yerr=[[a.evaluation.rate() - lo], [hi - a.evaluation.rate()]],
                                fmt="o", ms=3.5, color=colours[name], alpha=0.7, capsize=2)  # fmt: skip
        for a in model_based:
            if a.preset == preset:
                lo, hi = wilson_interval(a.evaluation.successes, len(a.evaluation.success))
                ax.errorbar(a.env_steps, a.evaluation.rate(), yerr=[[a.evaluation.rate() - lo], [hi - a.evaluation.rate()]],
                            fmt="*", ms=13, color="black", capsize=3, label="model-based (main job)")  # fmt: skip
        ax.set_xscale("log")
        ax.set(title=preset, xlabel="env steps learned from", ylim=(-0.02, 1.02))
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="lower right")  # the model-based star sits top left
    axes[0][0].set_ylabel("success rate (Wilson 95%)")
    return save_figure(fig, path, dpi=120)


def profile_figure(curves: dict[str, tuple], path: Path, title: str) -> Path:
    """Performance profiles: label -> (profile, low, high) over PROFILE_TAUS."""
    from pipeline.reporting.figures import plt, save_figure  # matplotlib (Agg) only when a figure is drawn

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for label, (profile, low, high) in curves.items():
        line = ax.plot(PROFILE_TAUS, profile, label=label)[0]
        ax.fill_between(PROFILE_TAUS, low, high, color=line.get_color(), alpha=0.15)
    ax.set(xlabel="success rate tau", ylabel="share of runs x families with success > tau", title=title, ylim=(-0.02, 1.02))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, path, dpi=120)
