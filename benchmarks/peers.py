"""Success against experience: model-free peers (train_peer, plan_eval planner=sb3) against the
model-based pipeline of the main job, from tracked runs; writes docs/results/peers.md and its
figures.

    python -m benchmarks.peers [--main-job DIR] [--tracking-uri URI] [--out-dir docs/results]
    python -m benchmarks.peers final-model [--main-job DIR]   # overrides that evaluate its final model

The runs come first (`bash scripts/peers.sh mixed`, `... hard`: training sweeps, evaluation
sweeps, and the main job's final model on the same episodes); this script only reads them
(`pipeline/reporting/peers.py` says what it reads and how it counts env steps). The evaluation
protocol (speed, evaluation seed, episodes) is conf/experiment/peer_eval.yaml's. Prints every
table and the target lines; the page's header names this command, the commit and the machine.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from pipeline.collect import SEEDS_PER_BASE
from pipeline.reporting import peers as rp
from pipeline.reporting.results import RESULTS_DIR, write_results_page
from pipeline.stats import wilson_interval
from pipeline.tracking import Tracker, TrackingError

REPO = Path(__file__).resolve().parents[1]

PROTOCOL_FILE = REPO / "conf" / "experiment" / "peer_eval.yaml"
FACTOR = 100.0  # the target: the model-based method against peers trained with up to this many times its env steps
PPO_1E5_LIMIT_MIN = 15.0


def protocol(args=None) -> dict:
    """conf/experiment/peer_eval.yaml's speed, evaluation seed and episodes (each overridable)."""
    node = OmegaConf.load(PROTOCOL_FILE)
    given = {k: getattr(args, k, None) for k in ("speed", "seed", "episodes")}
    return {
        "speed": float(given["speed"] if given["speed"] is not None else node.speed),
        "seed": int(given["seed"] if given["seed"] is not None else node.seed),
        "episodes": int(given["episodes"] if given["episodes"] is not None else node.episodes),
    }


def tracking_uri(given: str | None) -> str:
    return given or os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{REPO / 'outputs' / 'mlflow.db'}"


def pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def p_value(p: float) -> str:
    return f"{p:.2g}" if p >= 1e-3 else f"{p:.1e}"


def load(args) -> dict:
    # the stages' own client: MLflow's quiet settings (no progress bar per downloaded evaluation)
    # and a one-line error for a store that cannot be used
    client = Tracker(tracking_uri(args.tracking_uri), experiment="", artifact_root="").client()
    proto = protocol(args)
    peers = rp.attach(rp.peer_agents(client), rp.evaluations(client, proto, "policy_id"))
    if not peers:
        raise rp.PeerReportError(f"no evaluated peers in {client.tracking_uri} under {proto}: run `bash scripts/peers.sh mixed`")
    model_based = []
    evaluated = rp.evaluations(client, proto, "pair_id")
    for root in args.main_job:
        job = rp.main_job(Path(root))
        if job.model_id not in evaluated:
            print(f"no evaluation of the main job's final model at {root} (pair {job.model_id}) under {proto}; run:\n  "
                  f"python -m stages.plan_eval +experiment=peer_eval planner=escape {' '.join(final_model_overrides(job))}"
                  + (" (with +experiment=[peer_eval,hard] for the hard preset)" if job.preset != "mixed" else ""), file=sys.stderr)  # fmt: skip
            continue
        job.evaluation = evaluated[job.model_id]
        model_based.append(job)
    return {"protocol": proto, "peers": peers, "model_based": model_based, "uri": client.tracking_uri}


def final_model_overrides(job: rp.Agent) -> list[str]:
    return [f"predictor={job.parts['kind']}", f"predictor.artifact={job.parts['folder']}"]


def table(rows: list[dict], poi: dict) -> str:
    head = ("| preset | agent | budget | env steps | seeds | success per seed | pooled success (Wilson 95%) | IQM over seeds x families "
            "(95% stratified bootstrap) | P(model-based > it) | training rate | training time |\n|" + "---|" * 11)  # fmt: skip
    lines = [head]
    for r in rows:
        p = poi.get((r["preset"], r["agent"], r["budget"]))
        p_text = f"{p['p']:.2f} ({p['low']:.2f}-{p['high']:.2f})" if p else "-"
        rate = f"{r['steps_per_s']:.0f} steps/s" if r["steps_per_s"] else "-"
        wall = "-" if not r["wall_min"] else f"{r['wall_min']:.1f} min" if r["wall_min"] >= 1 else f"{60 * r['wall_min']:.0f} s"
        lines.append(
            f"| {r['preset']} | {r['agent']} | {r['budget']:,} | {r['env_steps']:,.0f} | {len(r['seeds'])} | "
            f"{' / '.join(pct(x) for x in r['per_seed'])} | {pct(r['success'])} ({pct(r['ci_low'])}-{pct(r['ci_high'])}), {r['episodes']} ep. | "
            f"{pct(r['iqm'])} ({pct(r['iqm_low'])}-{pct(r['iqm_high'])}) | {p_text} | {rate} | {wall} |"
        )
    return "\n".join(lines)


def model_based_section(mb: rp.Agent) -> str:
    ev = mb.evaluation
    lo, hi = wilson_interval(ev.successes, len(ev.success))
    parts = {k: v for k, v in mb.parts.items() if k not in ("folder", "kind")}
    sources = " + ".join(f"{v:,} ({k})" for k, v in parts.items())
    families = ", ".join(f"{f} {pct(r)}" for f, r in ev.family_rates().items())
    crashes = ", ".join(f"{k} {v}" for k, v in ev.crashes().items()) or "none"
    return (
        f"The main job's final model (`{mb.parts['folder']}`, {mb.parts['kind']} pair) learned from "
        f"**{mb.env_steps:,} env steps**: {sources}. On the evaluation episodes: **{pct(ev.rate())}** "
        f"({ev.successes}/{len(ev.success)}, Wilson 95% {pct(lo)}-{pct(hi)}). Per family: {families}. "
        f"Crashes by what was hit: {crashes}."
    )


def target_section(mb: rp.Agent, peers: list[rp.Agent]) -> tuple[str, str]:
    t = rp.target(mb, peers, FACTOR)
    head = ["| peer | budget | seed | env steps | its success | model-based only | peer only | points (model-based - peer) | McNemar p |",
            "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    lines = [f"Peers trained with at most {FACTOR:.0f} x {mb.env_steps:,} = {t['limit']:,.0f} env steps, each against the model-based "
             "model on the same episodes (exact McNemar):", "", *head]  # fmt: skip
    def pair_row(r: dict) -> str:
        a = r["agent"]
        return (f"| {a.name} | {a.budget:,} | {a.seed} | {a.env_steps:,} | {pct(a.evaluation.rate())} | {r['only_a']} | {r['only_b']} | "
                f"{r['points']:+.1f} | {p_value(r['p'])} |")  # fmt: skip

    def order(r: dict) -> tuple:
        return r["agent"].name, r["agent"].budget, r["agent"].seed

    lines += [pair_row(r) for r in sorted(t["rows"], key=order)]
    if t["beyond"]:
        lines += ["", f"Peers trained with more than {FACTOR:.0f}x its env steps (outside the target), on the same episodes:", "",
                  *head, *(pair_row(r) for r in sorted(t["beyond"], key=order))]  # fmt: skip
    best = t["best"]
    if best is None:
        verdict = f"no peer was trained with at most {t['limit']:,.0f} env steps: the target cannot be checked"
    else:
        a = best["agent"]
        met = best["points"] > 0 and best["p"] < 0.01
        largest = max(r["agent"].env_steps for r in t["rows"])
        word = ("MET" if met else "MISSED") if largest >= t["limit"] / 2 else "NOT CHECKED"
        short = "" if word != "NOT CHECKED" else (
            f" (peers were trained with at most {largest:,} env steps, {largest / mb.env_steps:.1f}x, not {FACTOR:.0f}x)")
        verdict = (
            f"{word}{short}: the model-based method ({pct(mb.evaluation.rate())} at {mb.env_steps:,} env steps) against the best "
            f"peer within {FACTOR:.0f}x, {a.name} at {a.env_steps:,} env steps (budget {a.budget:,}, seed {a.seed}): "
            f"{pct(a.evaluation.rate())}, {best['points']:+.1f} points, McNemar p = {p_value(best['p'])}; "
            f"its crashes: {', '.join(f'{k} {v}' for k, v in a.evaluation.crashes().items()) or 'none'}"
        )
    return "\n".join(lines), verdict


def crossover_section(rows: list[dict], mb: rp.Agent) -> str:
    lines = [f"Where each peer's pooled success passes the model-based {pct(mb.evaluation.rate())} ({mb.env_steps:,} env steps):", "",
             "| preset | peer | last budget at or below | first budget above | crossing (log-linear) | x model-based's env steps |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for (preset, name), c in sorted(rp.crossover([r for r in rows if r["preset"] == mb.preset], mb.evaluation.rate()).items()):
        below = f"{c['below']['env_steps']:,.0f} ({pct(c['below']['success'])})" if c["below"] else "- (above from the smallest)"
        above = f"{c['above']['env_steps']:,.0f} ({pct(c['above']['success'])})" if c["above"] else "never"
        at = f"{c['env_steps']:,.0f}" if c["env_steps"] else "-"
        ratio = f"{c['env_steps'] / mb.env_steps:.1f}x" if c["env_steps"] else "-"
        lines.append(f"| {preset} | {name} | {below} | {above} | {at} | {ratio} |")
    return "\n".join(lines)


def rate_line(rows: list[dict]) -> str:
    ppo = [r for r in rows if r["agent"].startswith("ppo/") and r["budget"] == 100_000 and r["wall_min"]]
    if not ppo:
        return "No 1e5-step PPO run was found: the training-time target is not measured."
    worst = max(ppo, key=lambda r: r["wall_min"])
    met = worst["wall_min"] <= PPO_1E5_LIMIT_MIN
    return (f"{'MET' if met else 'MISSED'}: training a 1e5-step PPO agent took at most {worst['wall_min']:.1f} min "
            f"({worst['preset']}, {worst['agent']}: {worst['steps_per_s']:.0f} env steps/s, mean over its seeds; limit {PPO_1E5_LIMIT_MIN:.0f} min)")  # fmt: skip


def profiles(grouped: dict, model_based: list[rp.Agent], rng, folder: Path) -> list[Path]:
    out = []
    for preset in sorted({k[0] for k in grouped}):
        curves = {}
        for a in model_based:
            if a.preset == preset:
                curves[f"model-based ({a.env_steps:,} steps)"] = rp.aggregate.performance_profile(rp.family_scores([a]), rp.PROFILE_TAUS, rng)
        for (p, name, budget), agents in grouped.items():
            if p == preset:
                curves[f"{name} {budget:.0e}"] = rp.aggregate.performance_profile(rp.family_scores(agents), rp.PROFILE_TAUS, rng)
        out.append(rp.profile_figure(curves, folder / f"peers_profiles_{preset}.png", f"performance profiles over families, {preset}"))
    return out


def report(args, argv: list[str]) -> None:
    data = load(args)
    rng = np.random.default_rng(args.bootstrap_seed)
    peers, mbs = data["peers"], data["model_based"]
    grouped = rp.groups(peers)
    rows = [rp.group_row(k, v, rng) for k, v in grouped.items()]
    poi = {(r["preset"], r["agent"], r["budget"]): r for mb in mbs for r in rp.improvement(mb, grouped, rng)}
    folder = Path(args.out_dir)
    figure = rp.success_figure(rows, grouped, mbs, folder / "peers_success_vs_steps.png")
    profile_paths = profiles(grouped, mbs, rng, folder)
    proto = data["protocol"]
    sections = [
        f"Every policy and the model-based final model drive the same {proto['episodes']} episodes of each preset at {proto['speed']:g} m/s "
        f"(plan_eval `seed={proto['seed']}`: reset seeds {proto['seed'] * SEEDS_PER_BASE:,} + k, which no training episode uses). "
        f"Runs read from `{data['uri']}`; the main job from " + ", ".join(f"`{Path(m).resolve()}`" for m in args.main_job) + ".",
        "![success vs env steps](peers_success_vs_steps.png)",
        "## Success against experience\n\n" + table(rows, poi),
    ]
    lines = [rate_line(rows)]
    for mb in mbs:
        target_table, verdict = target_section(mb, peers)
        sections += ["## The model-based pipeline\n\n" + model_based_section(mb), "## Target: against peers with up to 100x its experience\n\n" + target_table + "\n\n" + verdict,
                     "## Crossover\n\n" + crossover_section(rows, mb)]  # fmt: skip
        lines.append(verdict)
    sections.append("## Performance profiles\n\n" + "\n".join(f"![profiles]({p.name})" for p in profile_paths))
    sections.append("## Targets\n\n" + "\n".join(f"- {x}" for x in lines))
    episodes = f"{proto['episodes']} per policy and for the model-based model (plan_eval seed={proto['seed']}, {proto['speed']:g} m/s)"
    page = write_results_page("peers", "Model-free peers against the model-based pipeline", "\n\n".join(sections),
                              command=" ".join(["python -m benchmarks.peers", *argv]), episodes=episodes, folder=folder)  # fmt: skip
    print(table(rows, poi))
    for line in lines:
        print(line)
    print(f"wrote {page}, {figure}, " + ", ".join(str(p) for p in profile_paths))


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", nargs="?", default="report", choices=("report", "final-model"))
    parser.add_argument("--main-job", action="append", default=None,
                        help="checkout where `bash scripts/main.sh` ran (default: this one); repeat for one per preset")  # fmt: skip
    parser.add_argument("--tracking-uri", default=None, help="default: MLFLOW_TRACKING_URI, else outputs/mlflow.db")
    parser.add_argument("--out-dir", default=str(RESULTS_DIR))
    parser.add_argument("--bootstrap-seed", type=int, default=0, help="the bootstrap's generator")
    for key, kind in (("speed", float), ("seed", int), ("episodes", int)):
        parser.add_argument(f"--{key}", type=kind, default=None, help=f"the evaluations' {key} (default: {PROTOCOL_FILE.name}'s)")
    return parser.parse_args(argv)


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    args.main_job = args.main_job or [str(REPO)]
    try:
        if args.command == "final-model":
            print(" ".join(final_model_overrides(rp.main_job(Path(args.main_job[0])))))
            return
        report(args, argv)
    except (rp.PeerReportError, TrackingError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
