"""The paper's retraining loop, run for several rounds and measured: does feeding the planner's
own experience back into the predictors (Algorithm 1, last line) lift its success?

    python -m benchmarks.retraining [--rounds 2] [--predictor fcn] [--config long_horizon_cem]
        [--preset mixed] [--speeds 15 20 25] [--warmup-episodes 50] [--collect-episodes 100]
        [--eval-episodes 100] [--from-scratch] [--train-override KEY=VALUE ...] [--jobs 2]
        [--workdir DIR] [--out outputs/retraining.json]

Round 0 is the pair trained on random-action warm-up only (`warmup_collect`, `train_predictors`).
Round k >= 1 drives the planner `--config` (a configuration of `benchmarks/planners.py`) with
round k-1's pair for `--collect-episodes` at each speed (plan_eval `seed=100+k`: never an
evaluation seed), then `retrain` fits round k's pair on the warm-up plus every round's experience
so far (aggregated, as DAgger does), continuing from round k-1's weights (`--from-scratch`: anew).
Every round's pair is then evaluated with the same planner on the same seeds (plan_eval `seed=0`,
`--eval-episodes` per speed): success with its Wilson 95% interval, and the exact McNemar test
against round 0 and against the round before, episode by episode.

Each step runs as its stage (`benchmarks/stage_runs.py`, tracking off, every path under
`--workdir`) and is skipped when its output exists, so an interrupted run resumes where it
stopped: the warm-up buffer, a round's experience buffers and its pair, each evaluation cell
(a JSON beside the pairs). To start from an existing pair, put its warm-up buffer at
`<workdir>/data/warmup.parquet` and the pair at `<workdir>/outputs/models/<predictor>-r0/`.
Prints the table, writes every cell (outcomes included) to `--out` and a plot of success
against round beside it, both atomically.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core per job

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.planners import CONFIGS, PREDICTOR_OVERRIDES, preset_overrides, with_experiments  # noqa: E402
from benchmarks.stage_runs import evaluate_plan, run_stage  # noqa: E402
from pipeline.io import publish, write_text_atomic  # noqa: E402
from pipeline.stats import paired_difference, rate_fields  # noqa: E402

COLLECT_SEED_BASE = 100  # round k collects with plan_eval seed=100+k; evaluation uses seed=0
EVAL_SEED = 0
ERROR_KEYS = ("cav_pos_rmse_1step_m", "cav_pos_err_10step_m", "hdv_pos_rmse_1step_m", "hdv_pos_err_10step_m")


def pair_dir(workdir: Path, kind: str, k: int) -> Path:
    return workdir / "outputs" / "models" / f"{kind}-r{k}"


def has_pair(folder: Path) -> bool:
    return (folder / "manifest.json").exists()


def speed_tag(speed: float) -> str:
    return f"{speed:g}"


def compare(cell: dict, reference: dict) -> dict:
    """`cell` against `reference` (another round at the same speed), seed by seed."""
    return paired_difference(dict(zip(cell["seeds"], cell["outcomes"])), dict(zip(reference["seeds"], reference["outcomes"])))


def assemble(cells: list[dict]) -> list[dict]:
    """Adds the Wilson interval and the paired comparisons (round 0, the round before) to each
    evaluation cell {round, speed, seeds, outcomes, ...}."""
    by_key = {(c["round"], c["speed"]): c for c in cells}
    out = []
    for c in sorted(cells, key=lambda c: (c["speed"], c["round"])):
        row = {**c, **rate_fields(sum(c["outcomes"]), len(c["outcomes"]))}
        if c["round"] > 0:
            row["vs_round_0"] = compare(c, by_key[(0, c["speed"])])
            row["vs_previous"] = compare(c, by_key[(c["round"] - 1, c["speed"])])
        out.append(row)
    return out


def format_table(rows: list[dict], fits: dict[int, dict]) -> str:
    speeds = sorted({r["speed"] for r in rows})
    rounds = sorted({r["round"] for r in rows})
    at = {(r["round"], r["speed"]): r for r in rows}
    head = "| round | training episodes | " + " | ".join(f"{speed_tag(v)} m/s (Wilson 95%)" for v in speeds)
    head += " | road-edge crashes | vs round 0 (points, McNemar p) |"
    lines = [head, "|" + "---|" * (4 + len(speeds))]
    for k in rounds:
        cells = [at[(k, v)] for v in speeds]
        rates = " | ".join(f"{100 * c['success_rate']:.0f}% ({100 * c['ci_low']:.0f}-{100 * c['ci_high']:.0f})" for c in cells)
        edges = " / ".join(str(c.get("crashes_road_edge", "?")) for c in cells)
        vs = "-" if k == 0 else "; ".join(f"{c['vs_round_0']['difference_points']:+.0f}, p={c['vs_round_0']['mcnemar_p']:.2g}" for c in cells)
        lines.append(f"| {k} | {fits.get(k, {}).get('merged_episodes', '?')} | {rates} | {edges} | {vs} |")
    lines.append("")
    lines.append("| round | " + " | ".join(f"before -> after {key}" for key in ERROR_KEYS) + " |")
    lines.append("|" + "---|" * (1 + len(ERROR_KEYS)))
    for k in rounds[1:]:
        fit = fits.get(k, {})
        vals = " | ".join(f"{fit.get('before_' + key, float('nan')):.4f} -> {fit.get('after_' + key, float('nan')):.4f}" for key in ERROR_KEYS)
        lines.append(f"| {k} | {vals} |")
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for v in sorted({r["speed"] for r in rows}):
        at = sorted((r for r in rows if r["speed"] == v), key=lambda r: r["round"])
        k = [r["round"] for r in at]
        rate = [r["success_rate"] for r in at]
        err = [[max(0.0, r["success_rate"] - r["ci_low"]) for r in at], [max(0.0, r["ci_high"] - r["success_rate"]) for r in at]]
        ax.errorbar(k, rate, yerr=err, marker="o", capsize=3, label=f"{speed_tag(v)} m/s")
    ax.set_xlabel("retraining round (0: warm-up only)")
    ax.set_ylabel("success rate (Wilson 95%)")
    ax.set_xticks(sorted({r["round"] for r in rows}))
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with publish(path) as out:
        fig.savefig(out.tmp, format="png", dpi=120)
    plt.close(fig)
    return path


def _evaluate(overrides: list[str], models: Path, k: int, speed: float, episodes: int, cache: Path) -> dict:
    """One evaluation cell (round k's pair at one speed), cached in `cache`."""
    if cache.exists():
        return json.loads(cache.read_text())
    outcomes: list = []
    m = evaluate_plan([*overrides, f"speed={speed}", f"episodes={episodes}", f"seed={EVAL_SEED}"], models, outcomes)
    keep = {key: m[key] for key in m if key.startswith(("crashes_", "success_rate", "decision_ms"))}
    cell = {"round": k, "speed": speed, **keep, "seeds": [int(s) for s, _ in outcomes], "outcomes": [bool(ok) for _, ok in outcomes]}
    write_text_atomic(cache, json.dumps(cell))
    return cell


def warmup_episodes(path: Path) -> int:
    import pandas as pd

    return int(pd.read_parquet(path, columns=["episode"])["episode"].nunique())


def run(args: argparse.Namespace) -> tuple[list[dict], dict[int, dict]]:
    from joblib import Parallel, delayed

    work = args.workdir
    preset = preset_overrides(args.preset)
    predictor = PREDICTOR_OVERRIDES.get(args.predictor, [f"predictor={args.predictor}"])
    plan = with_experiments([*preset, *CONFIGS[args.config], *predictor])
    parallel = Parallel(n_jobs=args.jobs)

    if not (work / "data" / "warmup.parquet").exists():
        print(f"warm-up: {args.warmup_episodes} random-action episodes", flush=True)
        run_stage("warmup_collect", work, "warmup", *preset, f"episodes={args.warmup_episodes}")
    first = pair_dir(work, args.predictor, 0)
    if not has_pair(first):
        print(f"round 0: training {args.predictor} on the warm-up", flush=True)
        run_stage("train_predictors", work, "train-r0", *preset, *predictor, f"predictor.artifact={first}", *args.train_override)

    fits: dict[int, dict] = {}
    for k in range(1, args.rounds + 1):
        before, after = pair_dir(work, args.predictor, k - 1), pair_dir(work, args.predictor, k)
        fit_file = work / "runs" / f"retrain-r{k}" / "metrics.json"
        if has_pair(after) and fit_file.exists():
            fits[k] = json.loads(fit_file.read_text())
            continue
        jobs, speeds = [], []
        for v in args.speeds:
            buffer = work / "data" / "experience" / f"r{k}-v{speed_tag(v)}.parquet"
            if not buffer.exists():  # plan_eval writes it atomically: it exists only when complete
                jobs.append(delayed(run_stage)("plan_eval", work, f"collect-r{k}-v{speed_tag(v)}", *plan, f"predictor.artifact={before}",
                                               f"paths.experience_file={buffer}", f"speed={v}", f"episodes={args.collect_episodes}",
                                               f"seed={COLLECT_SEED_BASE + k}", one_thread=True))  # fmt: skip
                speeds.append(v)
        print(f"round {k}: collecting {args.collect_episodes} episodes at {len(jobs)} speeds with round {k - 1}'s pair", flush=True)
        for v, (m, _) in zip(speeds, parallel(jobs)):
            print(f"  {v:g} m/s: on-policy success {100 * m['success_rate']:.0f}% (collection seeds)", flush=True)
        print(f"round {k}: retraining on warm-up + rounds 1-{k} ({'from scratch' if args.from_scratch else 'from round ' + str(k - 1)})", flush=True)
        fits[k], _ = run_stage("retrain", work, f"retrain-r{k}", *preset, *predictor, f"predictor.artifact={before}",
                               f"retrain.artifact={after}", "retrain.eval_episodes=0", f"retrain.from_scratch={str(args.from_scratch).lower()}", *args.train_override)  # fmt: skip
        published = json.loads((fit_file.parent / "run_info.json").read_text())["artifact_after"]
        if Path(published) != after:  # retrain never overwrites: a leftover folder makes it pick a new name
            raise RuntimeError(f"retrain published {published}, expected {after}: remove the stale {after} or use a new --workdir")
    fits[0] = {"merged_episodes": warmup_episodes(work / "data" / "warmup.parquet")}

    print(f"evaluating rounds 0-{args.rounds} on {args.eval_episodes} episodes a speed (seed={EVAL_SEED})", flush=True)
    cells = parallel(
        delayed(_evaluate)(plan, pair_dir(work, args.predictor, k), k, v, args.eval_episodes, work / "eval" / f"r{k}-v{speed_tag(v)}-{args.eval_episodes}.json")
        for k in range(args.rounds + 1) for v in args.speeds
    )  # fmt: skip
    return assemble(list(cells)), fits


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--predictor", default="fcn")
    parser.add_argument("--config", default="long_horizon_cem", choices=list(CONFIGS))
    parser.add_argument("--preset", default="mixed", help="conf/experiment/<preset>.yaml (e.g. hard), else family mixed")
    parser.add_argument("--speeds", type=float, nargs="+", default=[15.0, 20.0, 25.0])
    parser.add_argument("--warmup-episodes", type=int, default=50)
    parser.add_argument("--collect-episodes", type=int, default=100)
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--from-scratch", action="store_true", help="retrain each round anew instead of from the last round")
    parser.add_argument("--train-override", nargs="*", default=[], metavar="KEY=VALUE",
                        help="overrides for train_predictors and retrain (e.g. predictor.epochs=50)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--workdir", type=Path, default=None, help="kept between runs: an interrupted run resumes (default: a new temp folder)")
    parser.add_argument("--out", type=Path, default=REPO / "outputs" / "retraining.json")
    args = parser.parse_args(argv)
    for key in ("rounds", "warmup_episodes", "collect_episodes", "eval_episodes", "jobs"):
        if getattr(args, key) < (0 if key == "rounds" else 1):
            parser.error(f"--{key.replace('_', '-')}: must be {'>= 0' if key == 'rounds' else 'positive'}, got {getattr(args, key)}")
    args.workdir = args.workdir or Path(tempfile.mkdtemp(prefix="retraining-bench-"))
    return args


def main(argv=None) -> None:
    args = parse_args(argv)
    print(f"workdir {args.workdir}; {args.config}/{args.predictor}, preset {args.preset}, {args.rounds} rounds")
    rows, fits = run(args)
    print()
    print(format_table(rows, fits))
    write_text_atomic(args.out, json.dumps({"rows": rows, "fits": fits}, indent=1, default=str))
    print(f"written {args.out} and {plot(rows, args.out.with_suffix('.png'))}")


if __name__ == "__main__":
    main()
