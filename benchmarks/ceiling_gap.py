"""Planners against a reacting driver's ceiling, on the same episodes.

    python -m benchmarks.ceiling_gap --ceiling CALIBRATION.json --rows NAME=DIR [NAME=DIR ...]
                                     [--within 2] [--page NAME [--results-dir docs/results] [--command TEXT]]

`--ceiling`: what `python -m benchmarks.calibration --seed S --reactive 0 --out CALIBRATION.json`
wrote for one cell (`--families mixed` or `--preset hard`, one speed): which of plan_eval
`seed=S`'s episodes a search on copies of the true simulator, started once the error shows,
escapes. `--rows NAME=DIR`: the experience buffers (`*.parquet`, searched recursively) of plan_eval
runs under DIR, e.g. what `benchmarks/value.sh` left in `$OUT/<preset>/eval/value`. A row must
hold exactly the calibration's episodes at its speed, each once, with the family the calibration
drew for it; anything else is refused, naming the row, before a table is written.

Per row: its success against the ceiling's with Wilson 95% intervals, the episodes it lost that
the ceiling escapes and those it saved that the ceiling does not (a planner may act before the
error shows), the exact McNemar test, and whether it comes within `--within` points of the
ceiling; then the same per family. `--page NAME` publishes it as docs/results/NAME.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from pipeline.collect import episode_seeds
from pipeline.data.buffer import read_buffer
from pipeline.errors import UserError
from pipeline.reporting.peers import episode_outcomes
from pipeline.reporting.results import RESULTS_DIR, module_command, named_folders, page_name, write_results_page
from pipeline.stats import paired_difference, wilson_interval


class CeilingGapError(UserError):
    """A calibration or a row that cannot be compared (named in the message)."""


@dataclass(frozen=True)
class Ceiling:
    """Which episodes a reacting driver escapes: reset seed -> escaped, and the failed seeds' families."""

    path: Path
    cell: str
    speed: float
    plan_eval_seed: int
    escaped: dict[int, bool]
    failed_family: dict[int, str]


def read_ceiling(path: Path) -> Ceiling:
    """The one cell of a calibration JSON, with the episodes it searched."""
    try:
        rows = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise CeilingGapError(f"{path}: no such calibration file (python -m benchmarks.calibration --seed S --reactive 0 --out {path})") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CeilingGapError(f"{path}: not a calibration JSON ({e})") from None
    if not isinstance(rows, list) or len(rows) != 1 or not isinstance(rows[0], dict):
        raise CeilingGapError(f"{path}: expected the calibration of one cell (one family or preset, one speed), got {len(rows) if isinstance(rows, list) else type(rows).__name__} rows")  # fmt: skip
    row = rows[0]
    for key in ("family", "speed", "escape_seeds", "escape_failed_seeds", "escape_failed_families", "reactive_delay_s"):
        if key not in row:
            raise CeilingGapError(f"{path}: the cell has no {key!r} (written by an older benchmarks.calibration? run it again)")
    if row["reactive_delay_s"] is None:
        raise CeilingGapError(f"{path}: the search started at the first step, with the scripted timing known: not a reacting driver's ceiling (run it with --reactive 0)")  # fmt: skip
    seed = row.get("plan_eval_seed")
    seed = 0 if seed is None else int(seed)  # seeds 0..N-1 are plan_eval seed=0's episodes
    searched = [int(s) for s in episode_seeds(seed, int(row["escape_seeds"]))]
    failed = [int(s) for s in row["escape_failed_seeds"]]
    if not set(failed) <= set(searched) or len(row["escape_failed_families"]) != len(failed):
        raise CeilingGapError(f"{path}: its failed seeds are not among the episodes it searched, or have no family each")
    return Ceiling(
        path=Path(path),
        cell=str(row["family"]),
        speed=float(row["speed"]),
        plan_eval_seed=seed,
        escaped={s: s not in set(failed) for s in searched},
        failed_family=dict(zip(failed, map(str, row["escape_failed_families"]))),
    )


def read_row(name: str, folder: Path, ceiling: Ceiling) -> pd.DataFrame:
    """One row's episodes (seed, family, success, collision), checked to be the ceiling's."""
    files = sorted(Path(folder).rglob("*.parquet"))
    if not files:
        raise CeilingGapError(f"row {name!r}: no experience buffers (*.parquet) under {folder}")
    parts = []
    for f in files:
        frame = read_buffer(f, made_by="plan_eval")
        parts.append(episode_outcomes(frame).assign(speed=frame.drop_duplicates("episode")["speed"].to_numpy()))
    episodes = pd.concat(parts, ignore_index=True)
    episodes = episodes[episodes["speed"] == ceiling.speed]
    repeated = sorted(episodes.loc[episodes["seed"].duplicated(), "seed"].unique())
    if repeated:
        raise CeilingGapError(f"row {name!r}: {len(repeated)} episodes appear twice under {folder} (two runs of the same episodes?), e.g. seed {repeated[0]}")  # fmt: skip
    seeds, wanted = set(episodes["seed"].astype(int)), set(ceiling.escaped)
    if seeds != wanted:
        missing, extra = sorted(wanted - seeds), sorted(seeds - wanted)
        raise CeilingGapError(
            f"row {name!r}: its episodes at {ceiling.speed:g} m/s are not the {len(wanted)} episodes of plan_eval seed={ceiling.plan_eval_seed} "
            f"that {ceiling.path} searched ({len(missing)} missing, e.g. {missing[:1]}; {len(extra)} others, e.g. {extra[:1]})"
        )  # fmt: skip
    by_seed = episodes.set_index(episodes["seed"].astype(int))
    for seed, family in ceiling.failed_family.items():
        if by_seed.at[seed, "family"] != family:
            raise CeilingGapError(f"row {name!r}: episode {seed} drew {by_seed.at[seed, 'family']!r} here and {family!r} in {ceiling.path} (another scenario?)")  # fmt: skip
    return by_seed.sort_index()


def _rate(successes: int, n: int) -> str:
    low, high = wilson_interval(successes, n)
    return f"{100 * successes / n:.1f}% ({100 * low:.0f}-{100 * high:.0f}%)"


def compare(ceiling: Ceiling, row: pd.DataFrame) -> dict:
    """A row against the ceiling on their episodes, and the seeds it lost that the ceiling escapes."""
    ok = {int(s): bool(v) for s, v in row["success"].items()}
    paired = paired_difference(ok, {s: ceiling.escaped[s] for s in ok})
    return {"n": len(ok), "successes": sum(ok.values()), "escaped": sum(ceiling.escaped[s] for s in ok),
            "lost": paired["only_reference"], "saved": paired["only_this_row"], "points": paired["difference_points"],
            "p": paired["mcnemar_p"], "lost_seeds": {s for s in ok if ceiling.escaped[s] and not ok[s]}}  # fmt: skip


def tables(ceiling: Ceiling, rows: dict[str, pd.DataFrame], within: float) -> tuple[list[str], list[str]]:
    """The markdown lines, and one target line per row."""
    lines = ["| row | episodes | success (Wilson 95%) | reactive ceiling | points to the ceiling | lost where the ceiling escapes | saved where it does not | McNemar p | crashes of the lost episodes |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    verdicts, compared = [], {name: compare(ceiling, row) for name, row in rows.items()}
    for name, row in rows.items():
        c = compared[name]
        lost_hits = row.loc[sorted(c["lost_seeds"]), "collision"].value_counts()
        hits = ", ".join(f"{k} {v}" for k, v in lost_hits.items()) or "-"
        lines.append(f"| {name} | {c['n']} | {_rate(c['successes'], c['n'])} | {_rate(c['escaped'], c['n'])} | {c['points']:+.1f} "
                     f"| {c['lost']} | {c['saved']} | {c['p']:.2g} | {hits} |")  # fmt: skip
        met = c["points"] >= -within
        verdicts.append(f"{'MET' if met else 'MISSED'}: {name} {100 * c['successes'] / c['n']:.1f}% against the reacting driver's "
                        f"{100 * c['escaped'] / c['n']:.1f}% on the same {c['n']} episodes, {c['points']:+.1f} points (within {within:g}: {'yes' if met else 'no'})")  # fmt: skip
    families = sorted(set().union(*(set(r["family"]) for r in rows.values())))
    lines += ["", f"| family | episodes | reactive ceiling | {' | '.join(rows)} |", "|---|---|---|" + "---|" * len(rows)]
    first = next(iter(rows.values()))
    for family in families:
        seeds = [s for s in first.index if first.at[s, "family"] == family]
        escaped = sum(ceiling.escaped[s] for s in seeds)
        cells = []
        for name, row in rows.items():
            won = int(row.loc[seeds, "success"].sum())
            lost = len(compared[name]["lost_seeds"].intersection(seeds))
            cells.append(f"{100 * won / len(seeds):.0f}% ({lost} lost)")
        lines.append(f"| {family} | {len(seeds)} | {100 * escaped / len(seeds):.0f}% | {' | '.join(cells)} |")
    return lines, verdicts


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ceiling", type=Path, required=True, help="a calibration JSON of one cell (--seed S --reactive 0)")
    parser.add_argument("--rows", nargs="+", required=True, metavar="NAME=DIR", help="plan_eval experience under DIR")
    parser.add_argument("--within", type=float, default=2.0, help="points under the ceiling the target allows (2)")
    parser.add_argument("--page", type=page_name, help="publish as docs/results/PAGE.md")
    parser.add_argument("--results-dir", type=Path, default=RESULTS_DIR)
    parser.add_argument("--command", help="the command the page names (default: this one); for scripts that call it")
    args = parser.parse_args(argv)
    named = named_folders(parser, "--rows", args.rows)
    if args.within < 0:
        parser.error(f"--within: must be >= 0 points, got {args.within:g}")
    try:
        ceiling = read_ceiling(args.ceiling)
        rows = {name: read_row(name, folder, ceiling) for name, folder in named.items()}  # every row checked before any table
        first, *others = rows
        for name in others:
            differ = rows[name]["family"] != rows[first]["family"]
            if differ.any():
                seed = int(rows[name].index[differ.to_numpy()][0])
                raise CeilingGapError(f"row {name!r}: episode {seed} drew {rows[name].at[seed, 'family']!r}, in row {first!r} {rows[first].at[seed, 'family']!r} (another scenario?)")  # fmt: skip
    except UserError as e:  # BufferFileError too: a missing or corrupt buffer, named
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
    lines, verdicts = tables(ceiling, rows, args.within)
    print("\n".join([*lines, "", *verdicts]))
    if args.page:
        body = "\n".join([
            f"Each row's episodes are the {len(ceiling.escaped)} episodes of plan_eval `seed={ceiling.plan_eval_seed}` at {ceiling.speed:g} m/s "
            f"({ceiling.cell}); the reactive ceiling is which of them a search on copies of the true simulator escapes when it starts once "
            f"the error shows (`{ceiling.path.name}`, from `python -m benchmarks.calibration --seed {ceiling.plan_eval_seed} --reactive 0`). "
            "A planner can save an episode the ceiling does not: it may act on what it sees before the error is visible.",
            "", *lines, "", *(f"- {v}" for v in verdicts),
        ])  # fmt: skip
        page = write_results_page(args.page, "Against a reacting driver's ceiling", body, command=args.command or module_command("benchmarks.ceiling_gap", argv),
                                  episodes=f"{len(ceiling.escaped)} a row", folder=args.results_dir)  # fmt: skip
        print(f"results page: {page}")


if __name__ == "__main__":
    main()
