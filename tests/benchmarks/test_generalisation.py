"""benchmarks/generalisation.py: the leave-one-family-out matrix from fake outcomes (rows,
columns, held-out marking, the paired comparison, the printed tables, the heat map), and one
tiny end-to-end run through the real stages (slow)."""

import importlib.util
import json
import sys
from pathlib import Path

import pandas as pd
import pytest

from pipeline.sim.families import stochastic_families
from pipeline.stats import mcnemar_exact, wilson_interval

REPO = Path(__file__).resolve().parents[2]


def _load():
    spec = importlib.util.spec_from_file_location("generalisation_benchmark", REPO / "benchmarks" / "generalisation.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


gen = _load()
FAMS = list(stochastic_families())


def fake_outcomes(columns, rows, fail):
    """Every episode a success except those in `fail[(row, column)]` (a set of (speed, seed))."""
    out = {}
    for row in rows:
        for col in columns:
            keys = [(v, s) for v, n in zip(col.speeds_mps, col.episodes) for s in range(n)]
            out[(row, col.name)] = {k: k not in fail.get((row, col.name), set()) for k in keys}
    return out


@pytest.fixture
def matrix():
    """Rows all / all but cut_in / all but drift, columns cut_in / drift (5 episodes at 15 and 5
    at 25 m/s, seeds 0-4 each) and mixed@30 (seeds 0-9); row `all +30 m/s` on mixed@30 only."""
    rows = [*gen.training_sets(FAMS, ["cut_in", "drift"]), gen.speed_reference_row([30.0])]
    columns = gen.build_columns(["cut_in", "drift"], [15.0, 25.0], [30.0], 10)
    fail = {
        ("all", "cut_in"): {(15.0, 0)},  # 9/10 in-family
        # 3/10 held out: wins (15, 0) that `all` lost, loses 7 that `all` won
        ("all but cut_in", "cut_in"): {(15.0, 1), (15.0, 2), (15.0, 3), (15.0, 4), (25.0, 0), (25.0, 1), (25.0, 2)},
        ("all but drift", "drift"): {(25.0, 4)},  # 9/10 against all's 10/10
        ("all", "mixed@30"): {(30.0, s) for s in range(10)},
        ("all +30 m/s", "mixed@30"): {(30.0, 0), (30.0, 1), (30.0, 2)},  # 7/10 against all's 0/10
    }
    outcomes = fake_outcomes(columns, rows, fail)
    for col in columns[:2]:
        del outcomes[("all +30 m/s", col.name)]  # that row runs the out-of-range column only
    return rows, columns, gen.assemble(outcomes, rows, columns)


def test_training_sets_leave_exactly_one_family_out():
    sets = gen.training_sets(FAMS, ["cut_in", "double"])
    assert list(sets) == ["all", "all but cut_in", "all but double"]
    assert sets["all"] == FAMS
    assert sets["all but cut_in"] == [f for f in FAMS if f != "cut_in"]
    assert "double" not in sets["all but double"] and len(sets["all but double"]) == len(FAMS) - 1
    with pytest.raises(ValueError, match="unknown families"):
        gen.training_sets(FAMS, ["cut_inn"])


def test_episodes_split_evenly_over_speeds_and_columns_are_marked():
    assert gen.split_episodes(100, 3) == (34, 33, 33)
    assert gen.split_episodes(6, 3) == (2, 2, 2)
    with pytest.raises(ValueError):
        gen.split_episodes(2, 3)
    cols = gen.build_columns(["side_left"], [15.0, 20.0, 25.0], [30.0, 35.0], 100)
    assert [c.name for c in cols] == ["side_left", "mixed@30", "mixed@35"]
    assert cols[0].held_out_by == "all but side_left" and cols[0].episodes == (34, 33, 33)
    assert cols[1].scenario == "mixed" and cols[1].speeds_mps == (30.0,) and cols[1].episodes == (100,)
    assert cols[1].held_out_by is None


def test_assemble_marks_only_the_held_out_cells_and_pairs_them_with_the_reference(matrix):
    rows, columns, cells = matrix
    assert len(cells) == (len(rows) - 1) * len(columns) + 1
    assert [c["column"] for c in cells if c["row"] == "all +30 m/s"] == ["mixed@30"]
    held = {(c["row"], c["column"]) for c in cells if c["held_out"]}
    assert held == {("all but cut_in", "cut_in"), ("all but drift", "drift")}
    at = {(c["row"], c["column"]): c for c in cells}
    ref, out = at[("all", "cut_in")], at[("all but cut_in", "cut_in")]
    assert (ref["successes"], ref["episodes"]) == (9, 10)
    assert (out["successes"], out["episodes"]) == (3, 10)
    assert (out["ci_low"], out["ci_high"]) == pytest.approx(wilson_interval(3, 10))
    assert out["per_speed"] == {"15": [1, 5], "25": [2, 5]}
    d = out["vs_reference"]
    assert (d["only_this_row"], d["only_reference"]) == (1, 7)
    assert d["difference_points"] == pytest.approx(-60.0)
    assert d["mcnemar_p"] == pytest.approx(mcnemar_exact(1, 7))
    assert "vs_reference" not in ref
    drift = at[("all but drift", "drift")]["vs_reference"]
    assert (drift["only_this_row"], drift["only_reference"], drift["difference_points"]) == (0, 1, -10.0)
    assert len(out["outcomes"]) == 10 and out["outcomes"][0] == [15.0, 0, True]


def test_assemble_refuses_cells_that_did_not_run_the_same_seeds(matrix):
    rows, columns, _ = matrix
    outcomes = fake_outcomes(columns, rows, {})
    outcomes[("all but drift", "drift")] = {(15.0, s + 100): True for s in range(10)}  # 10 episodes, other seeds
    with pytest.raises(ValueError, match="unpaired"):
        gen.assemble(outcomes, rows, columns)


def test_tables_bracket_held_out_cells_and_print_the_paired_difference(matrix):
    _, columns, cells = matrix
    pooled = gen.pooled_families(cells, columns)
    assert [(p["row"], p["column"], p["successes"], p["episodes"]) for p in pooled] == [
        ("all", "families@15-25", 19, 20),
        ("all but cut_in", "families@15-25", 13, 20),
        ("all but drift", "families@15-25", 19, 20),
    ]
    table = gen.format_matrix(cells + pooled).splitlines()
    assert table[0] == "| trained on \\ tested on | cut_in | drift | mixed@30 | families@15-25 |"
    assert table[2] == "| all | 90% (60-98) | 100% (72-100) | 0% (0-28) | 95% (76-99) |"
    assert table[3].startswith("| all but cut_in | [30% (11-60)] | 100% (72-100) |")
    assert table[4].startswith("| all but drift | 100% (72-100) | [90% (60-98)] |")
    assert table[5] == "| all +30 m/s | - | - | 70% (40-89) | - |"
    assert sum(line.count("[") for line in table) == 2
    held = gen.format_held_out(cells).splitlines()
    assert len(held) == 4
    # last column: the rows that trained on the family (all but drift on cut_in, and the reverse)
    assert held[2] == f"| cut_in | 90% (60-98) | [30% (11-60)] | -60.0 | 1 / 7 | {mcnemar_exact(1, 7):.2g} | 100-100% |"
    assert held[3].startswith("| drift | 100% (72-100) | [90% (60-98)] | -10.0 | 0 / 1 |")
    assert gen.seen_by_others(cells, "mixed@30") == (0.7, 1.0)
    assert gen.seen_by_others([c for c in cells if c["row"] != "all but cut_in"], "drift") is None


def test_episode_outcomes_reads_the_cav_last_step_of_each_episode():
    rows = []
    for episode, seed, collision in ((0, 7, ""), (1, 8, "road_edge")):
        for step in range(3):
            for role in ("cav", "at_fault"):
                hit = collision if step == 2 else ""  # recorded on the last step only
                rows.append({"episode": episode, "seed": seed, "step": step, "role": role, "collision": hit})
    assert gen.episode_outcomes(pd.DataFrame(rows), 20.0) == {(20.0, 7): True, (20.0, 8): False}


def test_report_and_heatmap(matrix, tmp_path):
    _, columns, cells = matrix
    result = {"cells": cells, "pooled": gen.pooled_families(cells, columns), "columns": [c.__dict__ for c in columns],
              "options": {"episodes": 10, "speeds": [15.0, 25.0], "plan": ["planner=mpc"], "predictor": "linreg",
                          "warmup_episodes": 50}}  # fmt: skip
    text = gen.report(result)
    assert "mixed@30 (outside the warm-up speeds): all 0% (0-28) against 95% (76-99)" in text
    assert (f"all +30 m/s (that speed in its warm-up): 70% (40-89), +70.0 points against all on the same seeds "
            f"(7 / 0 discordant, McNemar p = {mcnemar_exact(7, 0):.2g})") in text  # fmt: skip
    png = gen.heatmap(cells, tmp_path / "matrix.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_options_refuse_a_warmup_too_short_to_cover_every_family():
    with pytest.raises(SystemExit):  # 3 speeds + 30 m/s for the speed reference row
        gen.parse_args(["--warmup-episodes", str(4 * len(FAMS) - 1)])
    assert gen.parse_args(["--warmup-episodes", str(3 * len(FAMS)), "--no-speed-reference"]).warmup_episodes == 18
    with pytest.raises(SystemExit):
        gen.parse_args(["--families", "no_such_family"])
    args = gen.parse_args(["--families", "cut_in", "--episodes", "3"])
    assert args.families == ["cut_in"] and args.plan == ["planner=mpc"] and args.ood_speeds == [30.0]
    columns = gen.build_columns(args.families, args.speeds, args.ood_speeds, args.episodes)
    plans = gen.row_plans(args, columns)
    assert list(plans) == ["all", "all but cut_in", "all +30 m/s"]
    assert plans["all but cut_in"][1] == [15.0, 20.0, 25.0] and len(plans["all but cut_in"][2]) == 2
    assert plans["all +30 m/s"][:2] == (FAMS, [15.0, 20.0, 25.0, 30.0])
    assert [c.name for c in plans["all +30 m/s"][2]] == ["mixed@30"]


@pytest.mark.slow
def test_a_tiny_matrix_end_to_end(tmp_path):
    """2 rows (all, all but cut_in) x 2 columns (cut_in, mixed@30) and all +30 m/s on mixed@30,
    3 episodes a cell."""
    out = tmp_path / "gen.json"
    gen.main(["--families", "cut_in", "--episodes", "3", "--warmup-episodes", str(4 * len(FAMS)),
              "--workdir", str(tmp_path / "work"), "--out", str(out)])  # fmt: skip
    result = json.loads(out.read_text())
    cells = {(c["row"], c["column"]): c for c in result["cells"]}
    assert set(cells) == {(r, c) for r in ("all", "all but cut_in") for c in ("cut_in", "mixed@30")} | {
        ("all +30 m/s", "mixed@30")}  # fmt: skip
    assert result["training_sets"]["all +30 m/s"]["speeds_mps"] == [15.0, 20.0, 25.0, 30.0]
    assert [k for k, c in cells.items() if c["held_out"]] == [("all but cut_in", "cut_in")]
    for c in cells.values():
        assert c["episodes"] == len(c["outcomes"]) == 3
        assert c["successes"] == sum(ok for _, _, ok in c["outcomes"])
    assert sorted(v for v, _, _ in cells[("all", "cut_in")]["outcomes"]) == [15.0, 20.0, 25.0]
    assert "cut_in" not in result["training_sets"]["all but cut_in"]["families"]
    assert out.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"
