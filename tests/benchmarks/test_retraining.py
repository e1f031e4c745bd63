"""benchmarks/retraining.py: the paired comparison of rounds, the table, the plot, the argument
checks, and one tiny run through the real stages that then resumes from its outputs (slow)."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from pipeline.stats import mcnemar_exact, wilson_interval

REPO = Path(__file__).resolve().parents[2]


def _load():
    spec = importlib.util.spec_from_file_location("retraining_benchmark", REPO / "benchmarks" / "retraining.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


rt = _load()


def cell(k, speed, outcomes, **extra):
    return {"round": k, "speed": speed, "seeds": list(range(len(outcomes))), "outcomes": outcomes, **extra}


@pytest.fixture
def rows():
    # 25 m/s: round 0 wins seeds 0-3 of 10; round 1 wins 0-7 (4 more, none lost); round 2 loses seed 0, wins 0-8 else
    r0 = [True] * 4 + [False] * 6
    r1 = [True] * 8 + [False] * 2
    r2 = [False] + [True] * 8 + [False]
    cells = [cell(0, 25.0, r0, crashes_road_edge=5), cell(1, 25.0, r1, crashes_road_edge=1), cell(2, 25.0, r2, crashes_road_edge=0),
             cell(0, 15.0, [True] * 10), cell(1, 15.0, [True] * 10), cell(2, 15.0, [True] * 9 + [False])]  # fmt: skip
    return rt.assemble(cells)


def test_each_round_is_compared_with_round_0_and_the_round_before_on_the_same_seeds(rows):
    at = {(r["round"], r["speed"]): r for r in rows}
    one, two = at[(1, 25.0)], at[(2, 25.0)]
    assert one["success_rate"] == 0.8 and (one["ci_low"], one["ci_high"]) == pytest.approx(wilson_interval(8, 10))
    assert one["vs_round_0"] == {"difference_points": 40.0, "only_this_row": 4, "only_reference": 0, "mcnemar_p": pytest.approx(mcnemar_exact(4, 0))}
    assert two["vs_round_0"]["only_this_row"] == 5 and two["vs_round_0"]["only_reference"] == 1  # seeds 4-8 gained, 0 lost
    assert two["vs_previous"] == {"difference_points": 0.0, "only_this_row": 1, "only_reference": 1, "mcnemar_p": 1.0}
    assert "vs_round_0" not in at[(0, 25.0)]


def test_unpaired_rounds_are_refused():
    a, b = cell(0, 25.0, [True, False]), cell(1, 25.0, [True, True])
    b["seeds"] = [5, 6]
    with pytest.raises(ValueError, match="unpaired cells: 4 episodes differ"):
        rt.assemble([a, b])


def test_table_and_plot(rows, tmp_path):
    fits = {0: {"merged_episodes": 50}, 1: {"merged_episodes": 350, "before_cav_pos_rmse_1step_m": 0.03, "after_cav_pos_rmse_1step_m": 0.005}}
    table = rt.format_table(rows, fits)
    assert "| 1 | 350 | 100% (72-100) | 80% (49-94) | ? / 1 | +0, p=1; +40, p=0.12 |" in table
    assert "| 1 | 0.0300 -> 0.0050 |" in table
    path = rt.plot(rows, tmp_path / "rounds.png")
    assert path.stat().st_size > 1000 and not list(tmp_path.glob(".*tmp*"))


@pytest.mark.parametrize("flag", ["--collect-episodes=0", "--eval-episodes=-1", "--rounds=-1", "--jobs=0"])
def test_bad_arguments_name_the_flag(flag, capsys):
    with pytest.raises(SystemExit):
        rt.parse_args([flag])
    assert flag.split("=")[0] in capsys.readouterr().err


@pytest.mark.slow
def test_one_tiny_round_through_the_stages_then_resumes(tmp_path):
    argv = ["--rounds", "1", "--predictor", "linreg", "--config", "paper", "--speeds", "20", "--warmup-episodes", "4",
            "--collect-episodes", "2", "--eval-episodes", "2", "--jobs", "1", "--train-override", "predictor.epochs=2",
            "--workdir", str(tmp_path / "work"), "--out", str(tmp_path / "out.json")]  # fmt: skip
    rt.main(argv)
    out = json.loads((tmp_path / "out.json").read_text())
    assert [(r["round"], r["episodes"]) for r in out["rows"]] == [(0, 2), (1, 2)]
    assert out["fits"]["1"]["merged_episodes"] == 4 + 2 and out["fits"]["0"]["merged_episodes"] == 4
    assert (tmp_path / "work/outputs/models/linreg-r1/manifest.json").exists()
    assert (tmp_path / "work/data/experience/r1-v20.parquet").exists()
    before = (tmp_path / "work/outputs/models/linreg-r1/cav.pt").read_bytes()
    rt.main(argv)  # everything exists: nothing is redone, the same figures come back
    assert (tmp_path / "work/outputs/models/linreg-r1/cav.pt").read_bytes() == before
    assert not (tmp_path / "work/outputs/models/linreg-r1-2").exists()
    assert json.loads((tmp_path / "out.json").read_text())["rows"] == out["rows"]
