"""How far the learned models carry: train the predictors on warm-up data
from some scenario families, evaluate the MPC on the family left out and on a speed outside
the warm-up range; a train x test success matrix.

    python benchmarks/generalisation.py [--episodes 100] [--predictor linreg] [--speeds 15 20 25]
        [--ood-speeds 30] [--warmup-episodes 50] [--families cut_in drift ...]
        [--plan planner=mpc ...] [--workdir DIR] [--out outputs/generalisation.json]

Rows (training sets; one warm-up buffer and one predictor pair each, trained once and reused by
every column): `all` (every registered family: the reference) and `all but F` for each F of
`--families` (default: every registered family). Every row's warm-up has the same
`--warmup-episodes` (at least speeds x families, so each row sees every one of its families),
cycling through `--speeds` and that row's families. Then `all +30 m/s` (unless
`--no-speed-reference`): every family, warm-up at `--speeds` plus `--ood-speeds`, tested on the
`mixed@V` columns only: the in-range figure the out-of-range speed is compared with.

Columns (test sets): each family F of `--families` at the warm-up speeds, pooled: the cell's
`--episodes` split evenly over the speeds (34/33/33 for 100), speed i run with plan_eval
`seed=i`; then `mixed@V` for each `--ood-speeds` V (outside the warm-up range), `--episodes`
at `seed=0`. Within a column every row sees the same episode seeds, so cells are paired.
`families@15-25` is derived: each row's family columns pooled (what `mixed` at the warm-up
speeds would give), beside which the `mixed@V` column reads as the speed extrapolation.

Held-out cells (printed in [brackets], outlined in the heat map): row `all but F` in column F.
Each is compared with the `all` row in column F (the in-family figure) on the same seeds: the
difference in points and the exact McNemar p of the discordant seeds; beside it the range of
the other `all but G` rows in column F (they saw F): how far a different warm-up mix alone
moves a cell. `mixed@V` of `all +V m/s` is compared with `all` the same way.

`--plan` defaults to the paper's MPC (`planner=mpc`, n=30, h=3), which succeeds too rarely at
20-25 m/s on this physics for the matrix to show much; `--plan planner=mpc
+experiment=long_horizon` (h=10 plus a 10-step tail) is the configuration measured in the README.

Every stage runs as a subprocess (`benchmarks/stage_runs.py:run_stage`, one thread, tracking
off, every path under `--workdir`/<row>): warmup_collect and train_predictors once per row,
plan_eval once per (row, column, speed). The per-episode outcomes come from the experience
buffer each plan_eval writes (checked against its metrics.json). Writes the JSON of every cell
(outcomes included) to `--out` and a heat map beside it (`.png`), both atomically.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.stage_runs import run_stage  # noqa: E402
from pipeline.io import publish, write_text_atomic  # noqa: E402
from pipeline.sim.families import MIXED, stochastic_families  # noqa: E402

FAMILIES = stochastic_families()  # the suite this benchmark holds out from (grids are tests, not training data)
from pipeline.stats import paired_difference, rate_fields  # noqa: E402

REFERENCE = "all"  # the row trained on every registered family
WARMUP_SPEEDS_MPS = (15.0, 20.0, 25.0)  # the paper's speeds, warmup_collect's default
OOD_SPEEDS_MPS = (30.0,)

EpisodeKey = tuple[float, int]  # (nominal speed [m/s], reset seed): one episode of a column


@dataclass(frozen=True)
class Column:
    """One test set: plan_eval `scenario=<scenario>` run once per speed, `episodes[i]` episodes
    at `speeds_mps[i]` with `seed=i`. `held_out_by`: the row that never saw this family."""

    name: str
    scenario: str
    speeds_mps: tuple[float, ...]
    episodes: tuple[int, ...]
    held_out_by: str | None = None


def held_out_row(family: str) -> str:
    return f"all but {family}"


def speed_reference_row(ood_speeds_mps) -> str:
    """The row whose warm-up also covers the out-of-range speeds (tested on those columns only)."""
    return "all +" + "/".join(f"{v:g}" for v in ood_speeds_mps) + " m/s"


def training_sets(registered: list[str], held_out: list[str]) -> dict[str, list[str]]:
    """row name -> the families of its warm-up: `all`, then `all but F` per held-out F."""
    unknown = [f for f in held_out if f not in registered]
    if unknown:
        raise ValueError(f"unknown families {unknown}; registered: {registered}")
    if len(registered) < 2:
        raise ValueError("leave-one-family-out needs at least two registered families")
    sets = {REFERENCE: list(registered)}
    sets.update({held_out_row(f): [g for g in registered if g != f] for f in held_out})
    return sets


def split_episodes(total: int, parts: int) -> tuple[int, ...]:
    """`total` episodes over `parts` speeds as evenly as possible, the first ones larger."""
    if parts < 1 or total < parts:
        raise ValueError(f"cannot split {total} episodes over {parts} speeds (at least one each)")
    base, extra = divmod(total, parts)
    return tuple(base + (i < extra) for i in range(parts))


def speed_label(speeds_mps) -> str:
    return f"{min(speeds_mps):g}-{max(speeds_mps):g}" if len(speeds_mps) > 1 else f"{speeds_mps[0]:g}"


def build_columns(families: list[str], speeds_mps, ood_speeds_mps, episodes: int) -> list[Column]:
    """A pooled column per family at the warm-up speeds, then `mixed@V` per out-of-range speed."""
    pooled = split_episodes(episodes, len(speeds_mps))
    columns = [Column(f, f, tuple(speeds_mps), pooled, held_out_row(f)) for f in families]
    columns += [Column(f"{MIXED}@{v:g}", MIXED, (float(v),), (episodes,)) for v in ood_speeds_mps]
    return columns


def episode_outcomes(frame, speed_mps: float) -> dict[EpisodeKey, bool]:
    """(speed, seed) -> success of each episode of a plan_eval experience buffer: the CAV's
    last recorded step has no collision (an episode ends early only on a collision)."""
    cav = frame[frame["role"] == "cav"]
    last = cav.loc[cav.groupby("episode")["step"].idxmax()]
    return {(float(speed_mps), int(seed)): coll == "" for seed, coll in zip(last["seed"], last["collision"])}


def _per_speed(outcomes: dict[EpisodeKey, bool]) -> dict[str, list[int]]:
    speeds = sorted({v for v, _ in outcomes})
    return {f"{v:g}": [sum(ok for (s, _), ok in outcomes.items() if s == v), sum(s == v for s, _ in outcomes)]
            for v in speeds}  # fmt: skip


Outcomes = dict[tuple[str, str], dict[EpisodeKey, bool]]  # (row, column) -> that cell's episodes


def assemble(outcomes: Outcomes, rows: list[str], columns: list[Column]) -> list[dict]:
    """One dict per (row, column) that ran, rows then columns in order: success and its Wilson 95%
    interval, per-speed counts, whether the cell is held out, and (every row but the
    reference) the paired comparison with the reference row in that column."""
    cells = []
    for row in rows:
        for col in (c for c in columns if (row, c.name) in outcomes):  # a row may skip columns
            got = outcomes[(row, col.name)]
            cell = {"row": row, "column": col.name, "held_out": col.held_out_by == row,
                    **rate_fields(sum(got.values()), len(got)), "per_speed": _per_speed(got)}  # fmt: skip
            if row != REFERENCE and (REFERENCE, col.name) in outcomes:
                cell["vs_reference"] = paired_difference(got, outcomes[(REFERENCE, col.name)])
            cell["outcomes"] = [[v, s, ok] for (v, s), ok in sorted(got.items())]
            cells.append(cell)
    return cells


def pooled_families(cells: list[dict], columns: list[Column]) -> list[dict]:
    """Per row, its family columns pooled (same episodes per column: the mean of them)."""
    family_cols = {c.name for c in columns if c.scenario != MIXED}
    if not family_cols:
        return []
    label = f"families@{speed_label(next(c for c in columns if c.scenario != MIXED).speeds_mps)}"
    rows = list(dict.fromkeys(c["row"] for c in cells))
    pooled = []
    for row in rows:
        mine = [c for c in cells if c["row"] == row and c["column"] in family_cols]
        if not mine:
            continue
        counts = rate_fields(sum(c["successes"] for c in mine), sum(c["episodes"] for c in mine))
        pooled.append({"row": row, "column": label, "held_out": False, "derived": True, **counts})
    return pooled


def _cell_text(cell: dict) -> str:
    text = f"{100 * cell['success_rate']:.0f}% ({100 * cell['ci_low']:.0f}-{100 * cell['ci_high']:.0f})"
    return f"[{text}]" if cell["held_out"] else text


def format_matrix(cells: list[dict]) -> str:
    """Markdown table: a row per training set, a column per test set, success % (Wilson 95%);
    held-out cells in [brackets]."""
    rows = list(dict.fromkeys(c["row"] for c in cells))
    cols = list(dict.fromkeys(c["column"] for c in cells))
    at = {(c["row"], c["column"]): c for c in cells}
    lines = ["| trained on \\ tested on | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for row in rows:
        texts = [_cell_text(at[(row, col)]) if (row, col) in at else "-" for col in cols]
        lines.append(f"| {row} | " + " | ".join(texts) + " |")
    return "\n".join(lines)


def seen_by_others(cells: list[dict], column: str) -> tuple[float, float] | None:
    """(min, max) success in `column` of the `all but G` rows that did train on it: how much
    changing the warm-up mix moves a cell by itself. None without such rows."""
    rates = [c["success_rate"] for c in cells if c["column"] == column and c["row"] != REFERENCE and not c["held_out"]]
    return (min(rates), max(rates)) if rates else None


def format_held_out(cells: list[dict]) -> str:
    """Markdown table of the held-out cells against the reference row's in-family figure, with
    the spread of the other rows (which saw the family) in that column for scale."""
    ref = {c["column"]: c for c in cells if c["row"] == REFERENCE}
    lines = ["| family | all (in-family) | all but F (held out) | difference (points) "
             "| seeds only held-out / only all ok | McNemar p | rows that saw F (min-max) |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for c in (c for c in cells if c["held_out"] and "vs_reference" in c):
        d = c["vs_reference"]
        spread = seen_by_others(cells, c["column"])
        spread_text = f"{100 * spread[0]:.0f}-{100 * spread[1]:.0f}%" if spread else "-"
        lines.append(f"| {c['column']} | {_cell_text(ref[c['column']])} | {_cell_text(c)} "
                     f"| {d['difference_points']:+.1f} | {d['only_this_row']} / {d['only_reference']} "
                     f"| {d['mcnemar_p']:.2g} | {spread_text} |")  # fmt: skip
    return "\n".join(lines)


def heatmap(cells: list[dict], path: Path) -> Path:
    """Success of every cell as colour, with its % and interval; held-out cells outlined."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = list(dict.fromkeys(c["row"] for c in cells))
    cols = list(dict.fromkeys(c["column"] for c in cells))
    rate = np.full((len(rows), len(cols)), np.nan)
    fig, ax = plt.subplots(figsize=(1.5 * len(cols) + 2.5, 0.6 * len(rows) + 1.8))
    for c in cells:
        i, j = rows.index(c["row"]), cols.index(c["column"])
        rate[i, j] = c["success_rate"]
        ax.text(j, i, _cell_text(c).strip("[]").replace(" (", "\n("), ha="center", va="center", fontsize=7)
        if c["held_out"]:
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="black", linewidth=2.5))
    image = ax.imshow(rate, cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
    ax.set_xticks(range(len(cols)), cols, rotation=30, ha="right")
    ax.set_yticks(range(len(rows)), rows)
    ax.set_xlabel("tested on (outlined: the family the row's predictors never saw)")
    ax.set_ylabel("predictors trained on")
    fig.colorbar(image, ax=ax, label="success rate")
    fig.tight_layout()
    with publish(path) as out:
        fig.savefig(out.tmp, format="png", dpi=120)
    plt.close(fig)
    return path


class Progress:
    """One line per stage run: count, what ran, its result, its time and an estimate of the rest."""

    def __init__(self, total: int):
        self.total, self.done, self.start = total, 0, time.perf_counter()

    def line(self, what: str, seconds: float) -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.start
        left = elapsed / self.done * (self.total - self.done)
        print(f"[{self.done:>3}/{self.total}] {what} ({seconds:.1f} s; {elapsed / 60:.1f} min so far, "
              f"~{left / 60:.0f} min left)", flush=True)  # fmt: skip


def _list(values) -> str:
    return "[" + ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in values) + "]"


def train_row(row: str, families: list[str], speeds_mps: list[float], row_dir: Path, args, progress: Progress) -> dict:
    """Warm-up on `families` at `speeds_mps`, then the predictor pair: its metrics."""
    warmup = [f"episodes={args.warmup_episodes}", f"warmup.families={_list(families)}",
              f"warmup.speeds={_list(speeds_mps)}"]  # fmt: skip
    warm, t = run_stage("warmup_collect", row_dir, "warmup", *warmup, one_thread=True)
    progress.line(f"{row}: warmup_collect {args.warmup_episodes} episodes, {len(families)} families, "
                  f"{speed_label(speeds_mps)} m/s -> "
                  f"{warm['transitions_cav']} CAV transitions", t)  # fmt: skip
    trained, t = run_stage("train_predictors", row_dir, "train", f"predictor={args.predictor}", one_thread=True)
    cav, hdv = (trained.get(f"{who}_pos_rmse_1step_m", float("nan")) for who in ("cav", "hdv"))
    progress.line(f"{row}: train_predictors {args.predictor} -> 1-step position RMSE CAV {cav:.4f} m, "
                  f"HDV {hdv:.4f} m", t)  # fmt: skip
    return {"families": families, "speeds_mps": speeds_mps, "warmup": warm, "train": trained}


def evaluate_cell(row: str, col: Column, row_dir: Path, args, progress: Progress) -> dict[EpisodeKey, bool]:
    """plan_eval of this row's predictors on one column, once per speed; the outcomes."""
    from pipeline.data.buffer import read_buffer

    outcomes: dict[EpisodeKey, bool] = {}
    for seed, (speed, n) in enumerate(zip(col.speeds_mps, col.episodes)):
        run = f"plan-{col.name}-v{speed:g}".replace("@", "-at-")
        overrides = [*args.plan, f"predictor={args.predictor}", f"scenario={col.scenario}", f"speed={speed:g}",
                     f"episodes={n}", f"seed={seed}"]  # fmt: skip
        metrics, t = run_stage("plan_eval", row_dir, run, *overrides, one_thread=True)
        info = json.loads((row_dir / "runs" / run / "run_info.json").read_text())  # the stage's strings
        got = episode_outcomes(read_buffer(info["experience"], made_by="plan_eval"), speed)
        if len(got) != n or sum(got.values()) != metrics["successes"]:
            raise RuntimeError(f"{row} on {col.name} at {speed:g} m/s: the experience buffer gives "
                               f"{sum(got.values())}/{len(got)} successes, metrics.json "
                               f"{metrics['successes']}/{metrics['episodes']}")  # fmt: skip
        outcomes.update(got)
        progress.line(f"{row}: plan_eval {col.scenario} @{speed:g} m/s, {n} episodes, seed={seed} -> "
                      f"{metrics['successes']}/{n} ok", t)  # fmt: skip
    return outcomes


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100, help="episodes a cell (split over --speeds)")
    parser.add_argument("--predictor", default="linreg", help="predictor=<kind> of train_predictors and plan_eval")
    parser.add_argument("--speeds", type=float, nargs="+", default=list(WARMUP_SPEEDS_MPS),
                        help="warm-up and in-range test speeds [m/s]")
    parser.add_argument("--ood-speeds", type=float, nargs="*", default=list(OOD_SPEEDS_MPS),
                        help="speeds outside the warm-up range [m/s], tested on mixed")
    parser.add_argument("--warmup-episodes", type=int, default=50, help="warm-up episodes of every row")
    parser.add_argument("--families", nargs="+", default=list(FAMILIES), choices=list(FAMILIES),
                        help="the families to hold out and test on (the `all` row always has every one)")
    parser.add_argument("--plan", nargs="+", default=["planner=mpc"],
                        help="plan_eval overrides of the planner (e.g. planner=mpc +experiment=long_horizon)")
    parser.add_argument("--no-speed-reference", dest="speed_reference", action="store_false",
                        help="skip the row trained with the --ood-speeds in its warm-up too")
    parser.add_argument("--workdir", type=Path, default=None,
                        help="where every stage writes (default: a new temporary folder)")
    parser.add_argument("--out", type=Path, default=REPO / "outputs" / "generalisation.json")
    args = parser.parse_args(argv)
    if args.episodes < len(args.speeds):
        parser.error(f"--episodes {args.episodes}: at least one episode per speed ({len(args.speeds)})")
    speeds = len(args.speeds) + (len(args.ood_speeds) if args.speed_reference else 0)
    if args.warmup_episodes < speeds * len(FAMILIES):  # warm-up cycles speeds, then families
        parser.error(f"--warmup-episodes {args.warmup_episodes}: at least {speeds * len(FAMILIES)} "
                     f"(every speed x family), or a row does not see every family")  # fmt: skip
    inside = [v for v in args.ood_speeds if min(args.speeds) <= v <= max(args.speeds)]
    if inside:
        print(f"note: --ood-speeds {inside} lie inside the warm-up range {speed_label(args.speeds)} m/s")
    return args


def row_plans(args, columns: list[Column]) -> dict[str, tuple[list[str], list[float], list[Column]]]:
    """row -> (warm-up families, warm-up speeds, the columns it is tested on)."""
    sets = training_sets(list(FAMILIES), args.families)
    plans = {row: (fams, list(args.speeds), columns) for row, fams in sets.items()}
    if args.ood_speeds and args.speed_reference:
        ood_columns = [c for c in columns if c.scenario == MIXED]
        plans[speed_reference_row(args.ood_speeds)] = (list(FAMILIES), [*args.speeds, *args.ood_speeds], ood_columns)
    return plans


def run(args) -> dict:
    """Train every row, evaluate it on its columns; the JSON-ready result."""
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="generalisation-"))
    columns = build_columns(args.families, args.speeds, args.ood_speeds, args.episodes)
    plans = row_plans(args, columns)
    progress = Progress(sum(2 + sum(len(c.speeds_mps) for c in cols) for _, _, cols in plans.values()))
    print(f"{len(plans)} training sets x {len(columns)} test sets, {args.episodes} episodes a cell; "
          f"plan_eval {' '.join(args.plan)} predictor={args.predictor}; workdir {workdir}", flush=True)  # fmt: skip
    trained, outcomes = {}, {}
    for row, (families, speeds, cols) in plans.items():
        row_dir = workdir / re.sub(r"[^A-Za-z0-9_.]+", "-", row)
        trained[row] = train_row(row, families, speeds, row_dir, args, progress)
        for col in cols:
            outcomes[(row, col.name)] = evaluate_cell(row, col, row_dir, args, progress)
    cells = assemble(outcomes, list(plans), columns)
    return {
        "options": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()} | {"workdir": str(workdir)},
        "columns": [c.__dict__ for c in columns],
        "training_sets": trained,
        "cells": cells,
        "pooled": pooled_families(cells, columns),
        "minutes": (time.perf_counter() - progress.start) / 60,
    }


def report(result: dict) -> str:
    """The printed summary: the matrix, the held-out comparison, the out-of-range speeds."""
    cells = result["cells"]
    pooled = result["pooled"]
    opts = result["options"]
    text = [f"\nsuccess, {opts['episodes']} episodes a cell (family columns: {speed_label(opts['speeds'])} m/s "
            f"pooled); plan_eval {' '.join(opts['plan'])} predictor={opts['predictor']}, {opts['warmup_episodes']} "
            "warm-up episodes a row; [held out] = the family that row never saw", format_matrix(cells + pooled), "",
            "held out vs in-family, same seeds (difference = held out - all):", format_held_out(cells)]  # fmt: skip
    for col in (c for c in result["columns"] if c["scenario"] == MIXED):
        ref = next(c for c in cells if c["row"] == REFERENCE and c["column"] == col["name"])
        base = next((p for p in pooled if p["row"] == REFERENCE), None)
        within = f" against {_cell_text(base)} over the families at {speed_label(opts['speeds'])} m/s" if base else ""
        text.append(f"\n{col['name']} (outside the warm-up speeds): all {_cell_text(ref)}{within}")
        for c in (c for c in cells if c["column"] == col["name"] and c["row"].startswith("all +")):
            d = c["vs_reference"]
            text.append(f"  {c['row']} (that speed in its warm-up): {_cell_text(c)}, {d['difference_points']:+.1f} "
                        f"points against all on the same seeds ({d['only_this_row']} / {d['only_reference']} "
                        f"discordant, McNemar p = {d['mcnemar_p']:.2g})")  # fmt: skip
    return "\n".join(text)


def main(argv=None) -> None:
    args = parse_args(argv)
    result = run(args)
    print(report(result))
    write_text_atomic(args.out, json.dumps(result, indent=1))
    plot = heatmap(result["cells"] + result["pooled"], args.out.with_suffix(".png"))
    print(f"\nwritten {args.out} and {plot} ({result['minutes']:.1f} min)")


if __name__ == "__main__":
    main()
