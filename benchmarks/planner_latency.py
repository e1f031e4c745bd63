"""Decision time of the learned-model MPC planner against a per-sequence Python loop.

    python benchmarks/planner_latency.py [--models DIR] [--decisions 200] [--loop-decisions 20]

Random shooting with the linreg predictors (f_CAV, f_HDV) and the project's default TTC
cost, on ONE CPU thread, for n in {5, 10, 20, 30} sequences x h in {1, 3, 5, 10} steps.
A decision is the wall time of `MPCAgent.act`: history update, `prepare` and `optimize`
(measured on real states, driving `mixed` episodes at 20 m/s; a new seed when one ends).

Two implementations of the same decision, measured in the same run:
- vectorised: `pipeline.planning.dynamics.LearnedDynamics` under `MPCAgent.objective` (all n rollouts as one batch,
  HDV futures once per decision, the TTC cost on whole arrays);
- loop: `LoopDynamics` below, written straightforwardly: for each sequence and each step,
  the transfer logic (`apply_action`), `f_cav.predict` on one window, `f_hdv.predict` for
  each HDV, and the TTC cost pair by pair in scalar Python.
A check first scores one fixed action batch with both and prints their largest relative
difference.

Without `--models` the linreg artifacts are trained in a temporary folder first
(`stages.warmup_collect` with 20 episodes, then `stages.train_predictors`, ~10 s).
Targets: vectorised p50 <= 1 ms at n=30, h=10, and >= 20x faster than the loop there.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

from omegaconf import OmegaConf  # noqa: E402

from pipeline import components  # noqa: E402
from pipeline.planning.agents import MPCAgent  # noqa: E402
from pipeline.planning.cost import TTCCost  # noqa: E402
from pipeline.planning.dynamics import LearnedDynamics, ObservationWindow, Scene  # noqa: E402
from pipeline.planning.optimizers import RandomShooting  # noqa: E402
from pipeline.predictors import Predictor, load_pair  # noqa: E402
from pipeline.sim import N_ACTIONS, ControlState, CrashImminentEnv, apply_action  # noqa: E402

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
    """The MPC objective of `LearnedDynamics` + `MPCAgent.objective` (`prepare(scene)`, then
    `cost_of(actions)`), one sequence, one step and one vehicle at a time."""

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


class LoopAgent(MPCAgent):
    """`MPCAgent` whose objective is the loop's own cost_of."""

    def objective(self, scene: Scene):
        return self.dynamics.cost_of


def default_cost() -> tuple[TTCCost, float]:
    """The project's default cost and discount, from conf/planner/cost/ttc.yaml and mpc.yaml."""
    cost = components.build(OmegaConf.to_container(OmegaConf.load(REPO / "conf/planner/cost/ttc.yaml")), "planner.cost")
    return cost, float(OmegaConf.load(REPO / "conf/planner/mpc.yaml").discount)


def train_models(workdir: Path) -> Path:
    """Train the linreg pair into `workdir` through the project's stages; return its folder."""
    common = [f"paths.data_dir={workdir}/data", f"paths.output_dir={workdir}/outputs", "tracking.enabled=false"]
    for name, extra in (("warmup_collect", ["episodes=20"]), ("train_predictors", ["predictor=linreg"])):
        cmd = [sys.executable, "-m", f"stages.{name}", *common, f"hydra.run.dir={workdir}/runs/{name}", *extra]
        subprocess.run(cmd, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    return workdir / "outputs" / "models" / "linreg"


def make_agent(kind: str, f_cav: Predictor, f_hdv: Predictor, env: CrashImminentEnv, optimizer) -> MPCAgent:
    cost, discount = default_cost()
    agent = dict(cost=cost, discount=discount, tail_steps=0, crash_cost=1e6, warm_start=False, particles=1,
                 propagation="expectation", risk="mean", risk_alpha=0.1, window=WINDOW)  # fmt: skip
    if kind == "vectorised":
        return MPCAgent(LearnedDynamics(f_cav, f_hdv, env.scenario, np.random.default_rng(0)), optimizer, **agent)
    return LoopAgent(LoopDynamics(f_cav, f_hdv, cost, discount, env.scenario), optimizer, **agent)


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
        costs.append(agent.objective(scene)(actions))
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
    args = parser.parse_args()
    torch.set_num_threads(1)
    start = time.perf_counter()

    if args.models is None:
        workdir = Path(tempfile.mkdtemp(prefix="planner-latency-"))
        print(f"training linreg predictors in {workdir} ...", flush=True)
        args.models = train_models(workdir)
    f_cav, f_hdv = load_pair(args.models, window=WINDOW, kind="linreg")
    print(f"models: {args.models}; threads: torch {torch.get_num_threads()}, OMP {os.environ['OMP_NUM_THREADS']}")

    rel, count, nonzero, same = check_equal(f_cav, f_hdv, args.seed)
    print(
        f"check, one fixed batch of {count} sequences x 10 steps ({nonzero} with non-zero cost): "
        f"max relative cost difference vectorised vs loop {rel:.2e}, same argmin: {'yes' if same else 'NO'} "
        f"-> {'yes' if rel <= 1e-6 and same else 'NO'} (<= 1e-6)"
    )

    print(f"\n{args.decisions} vectorised / {args.loop_decisions} loop decisions per cell; times in ms")
    print(f"{'n':>3}{'h':>4}{'vec p50':>10}{'vec p99':>10}{'loop p50':>10}{'speed-up':>10}")
    results = {}
    for n in NS:
        for h in HS:
            v = decision_times("vectorised", f_cav, f_hdv, n, h, args.decisions, args.seed)
            lo = decision_times("loop", f_cav, f_hdv, n, h, args.loop_decisions, args.seed)
            v50, v99, l50 = np.percentile(v, 50), np.percentile(v, 99), np.percentile(lo, 50)
            results[(n, h)] = (v50, l50 / v50)
            print(f"{n:>3}{h:>4}{v50:>10.3f}{v99:>10.3f}{l50:>10.2f}{l50 / v50:>9.1f}x", flush=True)

    p50, speedup = results[TARGET_CELL]
    n, h = TARGET_CELL
    ok = p50 <= TARGET_P50_MS
    print(f"\nvectorised p50 <= {TARGET_P50_MS:g} ms at n={n}, h={h}: {'yes' if ok else 'NO'} ({p50:.3f} ms)")
    print(
        f"vectorised >= {TARGET_SPEEDUP:g}x faster than the loop at n={n}, h={h}: "
        f"{'yes' if speedup >= TARGET_SPEEDUP else 'NO'} ({speedup:.1f}x, p50 / p50)"
    )
    print(f"total runtime {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
