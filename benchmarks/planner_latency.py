"""Decision time of the learned-model MPC planner against a per-sequence Python loop, and of any
planner configuration against the same configuration at another git revision.

    python -m benchmarks.planner_latency [--models DIR] [--decisions 200] [--loop-decisions 20] [--page planner_latency]
    python -m benchmarks.planner_latency --against REV [--configs "" "planner=mpc h=3"] [--episodes 4] [--rounds 3]

Random shooting with the linreg predictors (f_CAV, f_HDV) and the project's default TTC
cost, on ONE CPU thread, for n in {5, 10, 20, 30} sequences x h in {1, 3, 5, 10} steps.
A decision is the wall time of `MPCAgent.act`: history update, `prepare` and `optimize`
(measured on real states, driving `mixed` episodes at 20 m/s; a new seed when one ends).

Two implementations of the same decision, measured in the same run:
- vectorised: `pipeline.planning.dynamics.LearnedDynamics` under the objective (all n rollouts as one batch,
  HDV futures once per decision, the TTC terms on whole arrays);
- loop: `LoopDynamics` below, written straightforwardly: for each sequence and each step,
  the transfer logic (`apply_action`), `f_cav.predict` on one window, `f_hdv.predict` for
  each HDV, and the TTC cost pair by pair in scalar Python.
A check first scores one fixed action batch with both and prints their largest relative
difference.

Without `--models` the linreg artifacts are trained in a temporary folder first
(`stages.warmup_collect` with 20 episodes, then `stages.train_predictors`, ~10 s).
Targets: vectorised p50 <= 1 ms at n=30, h=10, and >= 20x faster than the loop there.
`--page NAME` also publishes the table as docs/results/NAME.md (`--results-dir` elsewhere).

`--against REV`: plan_eval's decision times (p50, p99) of each configuration (plan_eval overrides;
"" is the default planner) in this tree and in a checkout of REV (a temporary git worktree),
with the same trained pair, on the same episodes, one thread, the two trees alternating for
`--rounds` rounds; prints each tree's median over the rounds and the ratio this / REV.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from omegaconf import OmegaConf

from pipeline import components
from pipeline.planning.agents import MPCAgent
from pipeline.planning.cost import TTCCost
from pipeline.planning.dynamics import LearnedDynamics, ObservationWindow, Scene
from pipeline.planning.objective import Objective
from pipeline.planning.optimizers import RandomShooting
from pipeline.predictors import Predictor, load_pair
from pipeline.reporting.results import RESULTS_DIR, module_command, page_name, write_results_page
from pipeline.sim import N_ACTIONS, ControlState, CrashImminentEnv, apply_action

REPO = Path(__file__).resolve().parents[1]
WINDOW = 5
NS = (5, 10, 20, 30)
HS = (1, 3, 5, 10)
TARGET_CELL = (30, 10)
TARGET_P50_MS = 1.0
TARGET_SPEEDUP = 20.0
WARMUP_DECISIONS = 5  # per cell, not recorded (first-call overheads)
ENV_CONFIG = {"family": "mixed", "speed": 20}


class LoopDynamics:
    """The MPC objective of `LearnedDynamics` + the default TTC objective (`prepare(scene)`, then
    `cost_of(actions)`), one sequence, one step and one vehicle at a time."""

    evaluations = 0

    def __init__(self, f_cav: Predictor, f_hdv: Predictor, cost: TTCCost, discount: float, scenario):
        self.f_cav, self.f_hdv, self.cost, self.discount, self.scenario = f_cav, f_hdv, cost, discount, scenario

    def prepare(self, scene: Scene) -> None:
        self.history = scene.history  # (w, 4, 9), oldest first
        self.edges_y = scene.edges_y

    def cost_of(self, actions: np.ndarray) -> np.ndarray:
        return np.array([self.sequence_cost(seq) for seq in actions])

    def sequence_cost(self, seq: np.ndarray) -> float:
        hist, w = self.history, len(self.history)
        cav_states = [hist[k, 0, :6] for k in range(w)]
        cav_controls = [hist[k, 0, 6:9] for k in range(1, w)]  # commands after each step but the last
        hdv_states = [[hist[k, j, :6] for k in range(w)] for j in range(1, hist.shape[1])]
        control = ControlState(*hist[-1, 0, 6:9])
        total = 0.0
        for k, action in enumerate(seq):
            control = apply_action(control, int(action), self.scenario)
            cav_controls.append(np.array(control.as_tuple()))
            cav = self.f_cav.predict(np.array(cav_states[-w:])[None], np.array(cav_controls[-w:])[None])[0]
            cav_states.append(cav)
            step_cost = self.edge_cost(cav[1], cav[3])
            for states in hdv_states:
                hdv = self.f_hdv.predict(np.array(states[-w:])[None])[0]
                states.append(hdv)
                ttc = float(self.cost.vehicle_ttc(cav[0:2], cav[2:4], hdv[0:2], hdv[2:4]))
                step_cost += 1.0 / ttc
            total += self.discount**k * step_cost
        return total

    def edge_cost(self, y: float, vy: float) -> float:
        """lambda * sum over the two road edges of 1/TTC (see TTCCost.__call__)."""
        c, total = self.cost, 0.0
        for edge_y in self.edges_y:
            gap = abs(edge_y - y) - c.edge_margin_m
            toward = vy * np.sign(edge_y - y)
            if gap <= 0:
                ttc = c.ttc_floor_s
            elif toward > 0:
                ttc = max(gap / toward, c.ttc_floor_s)
            else:
                ttc = np.inf
            if ttc < c.t_safe_s:
                total += 1.0 / ttc
        return c.lam * total


class LoopObjective:
    """An objective whose costs are the loop's own `cost_of`."""

    def of(self, dynamics: LoopDynamics, scene: Scene):
        return dynamics.cost_of


def default_cost() -> tuple[Objective, TTCCost]:
    """The project's TTC objective (conf/planner/cost/ttc.yaml) and eq. 4-6 with its values."""
    objective = components.build(OmegaConf.to_container(OmegaConf.load(REPO / "conf/planner/cost/ttc.yaml")), "planner.cost")
    ttc, edges = objective.terms["ttc"], objective.terms["road_edges"]
    if ttc.t_safe_s != edges.t_safe_s or ttc.weight != 1.0:
        raise SystemExit("the loop reference assumes one t_safe_s for both TTC terms and a vehicle weight of 1")
    geometry = TTCCost(t_safe_s=ttc.t_safe_s, d_s_m=ttc.d_s_m, lam=edges.weight, edge_margin_m=edges.edge_margin_m, circles=ttc.circles)
    return objective, geometry


def train_models(workdir: Path, kind: str = "linreg") -> Path:
    """Train the `kind` pair into `workdir` through the project's stages; return its folder."""
    common = [f"paths.data_dir={workdir}/data", f"paths.output_dir={workdir}/outputs", "tracking.enabled=false"]
    for name, extra in (("warmup_collect", ["episodes=20"]), ("train_predictors", [f"predictor={kind}"])):
        cmd = [sys.executable, "-m", f"stages.{name}", *common, f"hydra.run.dir={workdir}/runs/{name}", *extra]
        subprocess.run(cmd, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    return workdir / "outputs" / "models" / kind


MEASURE = """
import json, sys, tempfile
import torch
torch.set_num_threads(1)
from hydra import compose, initialize_config_dir
import pipeline.config
from pipeline.evaluation import evaluate
overrides, models, conf = json.loads(sys.argv[1]), sys.argv[2], sys.argv[3]
with initialize_config_dir(config_dir=conf, version_base="1.3"):
    cfg = compose("plan_eval", overrides + ["tracking.enabled=false", f"paths.run_dir={tempfile.mkdtemp()}"])
m, frame, _ = evaluate(pipeline.config.validate(cfg), models_dir=models, progress=False)
actions = frame[frame["vehicle_id"] == 0]["action"].tolist()
print(json.dumps({"p50": m["decision_ms_p50"], "p99": m["decision_ms_p99"], "actions": actions}))
"""


def measure_tree(tree: Path, overrides: list[str], models: Path) -> dict:
    """plan_eval's decision times for `overrides` with the code of `tree` (its own process, one thread)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cmd = [sys.executable, "-c", MEASURE, json.dumps(overrides), str(models), str(tree / "conf")]
    out = subprocess.run(cmd, cwd=tree, env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def against(rev: str, configs: list[str], predictor: str, episodes: int, rounds: int, models: Path | None) -> None:
    """This tree's decision times against `rev`'s, configuration by configuration (see the docstring)."""
    work = Path(tempfile.mkdtemp(prefix="latency-against-"))
    other = work / "reference"
    subprocess.run(["git", "worktree", "add", "--detach", str(other), rev], cwd=REPO, check=True, capture_output=True)
    try:
        models = models or train_models(work, predictor)
        print(f"reference {rev} at {other}; models {models}; {episodes} episodes a configuration, {rounds} rounds")
        print(f"{'configuration':<40}{'p50 this':>10}{'p50 ref':>10}{'ratio':>8}{'p99 this':>10}{'p99 ref':>10}{'ratio':>8}  same decisions")
        for config in configs:
            overrides = [o for o in config.split() if o] + [f"predictor={predictor}", f"episodes={episodes}"]
            runs = {"this": [], "ref": []}
            for _ in range(rounds):  # alternating, so both see the same machine load
                runs["this"].append(measure_tree(REPO, overrides, models))
                runs["ref"].append(measure_tree(other, overrides, models))
            med = {k: {q: float(np.median([r[q] for r in v])) for q in ("p50", "p99")} for k, v in runs.items()}
            same = all(a["actions"] == b["actions"] for a, b in zip(runs["this"], runs["ref"]))
            t, r = med["this"], med["ref"]
            print(f"{config or '(default)':<40}{t['p50']:>10.2f}{r['p50']:>10.2f}{t['p50'] / r['p50']:>8.2f}"
                  f"{t['p99']:>10.2f}{r['p99']:>10.2f}{t['p99'] / r['p99']:>8.2f}  {'yes' if same else 'NO'}", flush=True)  # fmt: skip
    finally:
        subprocess.run(["git", "worktree", "remove", "--force", str(other)], cwd=REPO, check=False, capture_output=True)


def make_agent(kind: str, f_cav: Predictor, f_hdv: Predictor, env: CrashImminentEnv, optimizer) -> MPCAgent:
    objective, geometry = default_cost()
    if kind == "vectorised":
        return MPCAgent(LearnedDynamics(f_cav, f_hdv, env.scenario, np.random.default_rng(0)), optimizer, objective, WINDOW)
    return MPCAgent(LoopDynamics(f_cav, f_hdv, geometry, objective.discount, env.scenario), optimizer, LoopObjective(), WINDOW)


def decision_times(kind: str, f_cav: Predictor, f_hdv: Predictor, n: int, h: int, decisions: int, seed: int) -> np.ndarray:
    """decision_ms of `decisions` MPC decisions on real episodes (after WARMUP_DECISIONS)."""
    env = CrashImminentEnv(config=ENV_CONFIG)
    agent = make_agent(kind, f_cav, f_hdv, env, RandomShooting(n, h, False, np.random.default_rng(seed)))
    episode = 0
    obs, _ = env.reset(seed=seed + episode)
    agent.reset(env, obs)
    while len(agent.decision_ms) < decisions + WARMUP_DECISIONS:
        obs, _, terminated, truncated, _ = env.step(agent.act(env, obs))
        if terminated or truncated:
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
            agent.reset(env, obs)
    env.close()
    return np.array(agent.decision_ms[WARMUP_DECISIONS:])


def check_equal(
    f_cav: Predictor, f_hdv: Predictor, seed: int, steps: int = 40, n: int = 64, h: int = 10
) -> tuple[float, int, int, bool]:
    """Score one fixed (n, h) action batch with both implementations, on the history reached
    after `steps` random actions in a real episode.

    Returns (max relative difference, sequences, sequences with non-zero cost, same argmin)."""
    env = CrashImminentEnv(config=ENV_CONFIG)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    history = ObservationWindow(WINDOW)
    history.reset(obs)
    for _ in range(steps):
        obs, *_ = env.step(int(rng.integers(N_ACTIONS)))
        history.push(obs)
    actions = rng.integers(N_ACTIONS, size=(n, h))
    costs = []
    for kind in ("vectorised", "loop"):
        agent = make_agent(kind, f_cav, f_hdv, env, None)
        scene = Scene.observe(env, history.array())
        agent.dynamics.prepare(scene)
        costs.append(agent.cost.of(agent.dynamics, scene)(actions))
    env.close()
    vec, loop = costs
    rel = np.abs(vec - loop) / np.maximum(np.maximum(np.abs(vec), np.abs(loop)), 1e-12)
    return float(rel.max()), n, int(np.count_nonzero(vec)), int(np.argmin(vec)) == int(np.argmin(loop))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", type=Path, default=None, help="folder with linreg cav.pt/hdv.pt (skips training)")
    parser.add_argument("--decisions", type=int, default=200, help="vectorised decisions per cell")
    parser.add_argument("--loop-decisions", type=int, default=20, help="loop decisions per cell")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--page", type=page_name, help="publish the table as docs/results/PAGE.md")
    parser.add_argument("--results-dir", type=Path, default=RESULTS_DIR)
    parser.add_argument("--against", metavar="REV", help="compare plan_eval decision times with this git revision instead")
    parser.add_argument("--configs", nargs="+", default=[""], help="with --against: plan_eval overrides per configuration")
    parser.add_argument("--predictor", default="linreg", help="with --against: the predictor kind both trees use")
    parser.add_argument("--episodes", type=int, default=4, help="with --against: episodes per measurement")
    parser.add_argument("--rounds", type=int, default=3, help="with --against: alternating measurements per tree")
    args = parser.parse_args()
    torch.set_num_threads(1)
    start = time.perf_counter()
    if args.against:
        against(args.against, args.configs, args.predictor, args.episodes, args.rounds, args.models)
        print(f"total runtime {time.perf_counter() - start:.1f} s")
        return

    if args.models is None:
        workdir = Path(tempfile.mkdtemp(prefix="planner-latency-"))
        print(f"training linreg predictors in {workdir} ...", flush=True)
        args.models = train_models(workdir)
    f_cav, f_hdv = load_pair(args.models, window=WINDOW, kind="linreg")
    print(f"models: {args.models}; threads: torch {torch.get_num_threads()}")

    rel, count, nonzero, same = check_equal(f_cav, f_hdv, args.seed)
    print(
        f"check, one fixed batch of {count} sequences x 10 steps ({nonzero} with non-zero cost): "
        f"max relative cost difference vectorised vs loop {rel:.2e}, same argmin: {'yes' if same else 'NO'} "
        f"-> {'yes' if rel <= 1e-6 and same else 'NO'} (<= 1e-6)"
    )

    print(f"\n{args.decisions} vectorised / {args.loop_decisions} loop decisions per cell; times in ms")
    print(f"{'n':>3}{'h':>4}{'vec p50':>10}{'vec p99':>10}{'loop p50':>10}{'speed-up':>10}")
    results, rows = {}, []
    for n in NS:
        for h in HS:
            v = decision_times("vectorised", f_cav, f_hdv, n, h, args.decisions, args.seed)
            lo = decision_times("loop", f_cav, f_hdv, n, h, args.loop_decisions, args.seed)
            v50, v99, l50 = np.percentile(v, 50), np.percentile(v, 99), np.percentile(lo, 50)
            results[(n, h)] = (v50, l50 / v50)
            print(f"{n:>3}{h:>4}{v50:>10.3f}{v99:>10.3f}{l50:>10.2f}{l50 / v50:>9.1f}x", flush=True)
            rows.append(f"| {n} | {h} | {v50:.2f} | {v99:.2f} | {l50:.1f} | {l50 / v50:.0f}x |")

    p50, speedup = results[TARGET_CELL]
    n, h = TARGET_CELL
    ok = p50 <= TARGET_P50_MS
    print(f"\nvectorised p50 <= {TARGET_P50_MS:g} ms at n={n}, h={h}: {'yes' if ok else 'NO'} ({p50:.3f} ms)")
    print(
        f"vectorised >= {TARGET_SPEEDUP:g}x faster than the loop at n={n}, h={h}: "
        f"{'yes' if speedup >= TARGET_SPEEDUP else 'NO'} ({speedup:.1f}x, p50 / p50)"
    )
    if args.page:
        body = "\n".join([
            f"Random shooting on the linreg pair (`{args.models}`) with the TTC cost, one CPU thread, decisions on real "
            "states of `mixed` episodes at 20 m/s; the loop scores each sequence step by step in Python, measured "
            f"in the same run. Largest relative cost difference between the two on one fixed batch: {rel:.1e}.",
            "",
            "| n | h | vectorised p50 (ms) | p99 (ms) | loop p50 (ms) | speed-up (p50 / p50) |",
            "| --- | --- | --- | --- | --- | --- |",
            *rows,
            "",
            f"At n={n}, h={h}: vectorised p50 {p50:.2f} ms (target <= {TARGET_P50_MS:g} ms: {'met' if ok else 'missed'}), "
            f"{speedup:.0f}x the loop (target >= {TARGET_SPEEDUP:g}x: {'met' if speedup >= TARGET_SPEEDUP else 'missed'}).",
        ])  # fmt: skip
        page = write_results_page(args.page, "Planner latency: vectorised against a per-sequence loop", body, command=module_command("benchmarks.planner_latency"),
                                  episodes=f"{args.decisions} vectorised and {args.loop_decisions} loop decisions a cell",
                                  folder=args.results_dir)  # fmt: skip
        print(f"results page: {page}")
    print(f"total runtime {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
