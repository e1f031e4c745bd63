"""benchmarks/ceiling_gap.py: planners against a reacting driver's ceiling on the same episodes,
and the refusal of anything that is not those episodes."""

import json
import re

import pandas as pd
import pytest

from benchmarks import ceiling_gap
from pipeline.collect import episode_seeds
from pipeline.data.buffer import COLUMNS, write_buffer
from tests.benchmarks.pages import published

SEEDS = [int(s) for s in episode_seeds(6, 6)]
FAMILIES = ["double", "side_left", "double", "cut_in", "side_left", "drift"]


def calibration(path, failed=(0,), reactive=0.0, seed=6, **extra):
    """A calibration JSON of mixed at 25 m/s over plan_eval seed=6's first 6 episodes; `failed`: indices."""
    row = {"family": "mixed", "speed": 25, "seeds": 6, "escape_seeds": 6, "keep_crash_rate": 1.0,
           "escape_rate": 1 - len(failed) / 6, "escape_failed_seeds": [SEEDS[i] for i in failed],
           "escape_failed_families": [FAMILIES[i] for i in failed], "reactive_delay_s": reactive,
           "plan_eval_seed": seed} | extra  # fmt: skip
    path.write_text(json.dumps([row]))
    return path


def experience(folder, crashes: dict[int, str], seeds=SEEDS, families=FAMILIES, speed=25.0, name="run.parquet"):
    """A plan_eval buffer: one CAV row per episode; `crashes`: episode index -> what it hit."""
    rows = [{c: 0.0 for c in COLUMNS} | {"episode": i, "seed": seed, "family": families[i], "speed": speed, "step": 0,
             "vehicle_id": 0, "role": "cav", "action": -1, "collision": crashes.get(i, ""), "scenario_params": "{}"}
            for i, seed in enumerate(seeds)]  # fmt: skip
    write_buffer(pd.DataFrame(rows), folder / name, config={})
    return folder


def test_each_row_is_counted_against_the_ceiling_episode_by_episode(tmp_path, capsys):
    ceiling = calibration(tmp_path / "cal.json", failed=(0,))  # the ceiling loses episode 0 (double)
    a = experience(tmp_path / "a", {0: "lead", 1: "road_edge"})  # loses 0 with the ceiling, and 1 on its own
    b = experience(tmp_path / "b", {2: "at_fault"})  # saves 0, loses 2
    argv = ["--ceiling", str(ceiling), "--rows", f"a={a}", f"b={b}", "--page", "gap", "--results-dir", str(tmp_path)]
    ceiling_gap.main(argv)
    page = published(tmp_path, "gap", "benchmarks.ceiling_gap", argv)
    rows = dict(re.findall(r"^\| ([ab]) \| 6 \| (.+) \|$", page, re.M))
    # success | ceiling | points | lost where the ceiling escapes | saved | McNemar p | crashes of the lost episodes
    assert rows["a"].split(" | ")[2:7] == ["-16.7", "1", "0", "1", "road_edge 1"]
    assert rows["b"].split(" | ")[2:7] == ["+0.0", "1", "1", "1", "at_fault 1"]
    assert rows["a"].startswith("66.7% (") and rows["b"].startswith("83.3% (") and " | 83.3% (" in rows["a"]
    assert "| double | 2 | 50% | 50% (0 lost) | 50% (1 lost) |" in page
    assert "| side_left | 2 | 100% | 50% (1 lost) | 100% (0 lost) |" in page
    assert "- MISSED: a 66.7% against the reacting driver's 83.3% on the same 6 episodes, -16.7 points (within 2: no)" in page
    assert "- MET: b 83.3% against the reacting driver's 83.3% on the same 6 episodes, +0.0 points (within 2: yes)" in page
    assert "plan_eval `seed=6` at 25 m/s (mixed)" in page


def test_within_sets_how_far_under_the_ceiling_is_met(tmp_path, capsys):
    ceiling = calibration(tmp_path / "cal.json", failed=())
    a = experience(tmp_path / "a", {1: "road_edge"})
    ceiling_gap.main(["--ceiling", str(ceiling), "--rows", f"a={a}", "--within", "20"])
    assert "MET: a 83.3% against the reacting driver's 100.0%" in capsys.readouterr().out
    ceiling_gap.main(["--ceiling", str(ceiling), "--rows", f"a={a}", "--within", "16"])
    assert "MISSED: a 83.3%" in capsys.readouterr().out


def refused(tmp_path, capsys, argv) -> str:
    with pytest.raises(SystemExit) as exit_:
        ceiling_gap.main([*argv, "--page", "gap", "--results-dir", str(tmp_path)])
    assert exit_.value.code != 0 and not (tmp_path / "gap.md").exists()
    return capsys.readouterr().err


def test_a_row_of_other_episodes_is_refused_naming_the_row(tmp_path, capsys):
    ceiling = calibration(tmp_path / "cal.json")
    other = experience(tmp_path / "other", {}, seeds=[int(s) for s in episode_seeds(1, 6)])
    err = refused(tmp_path, capsys, ["--ceiling", str(ceiling), "--rows", f"other={other}"])
    assert "row 'other': its episodes at 25 m/s are not the 6 episodes of plan_eval seed=6" in err
    short = experience(tmp_path / "short", {}, seeds=SEEDS[:5])
    assert "1 missing" in refused(tmp_path, capsys, ["--ceiling", str(ceiling), "--rows", f"short={short}"])
    slower = experience(tmp_path / "slower", {}, speed=20.0)
    assert "row 'slower'" in refused(tmp_path, capsys, ["--ceiling", str(ceiling), "--rows", f"slower={slower}"])


def test_episodes_twice_or_of_another_scenario_are_refused(tmp_path, capsys):
    ceiling = calibration(tmp_path / "cal.json")
    twice = experience(experience(tmp_path / "twice", {}), {}, name="again.parquet")
    assert "6 episodes appear twice under" in refused(tmp_path, capsys, ["--ceiling", str(ceiling), "--rows", f"twice={twice}"])
    drawn = experience(tmp_path / "drawn", {}, families=["cut_in", *FAMILIES[1:]])
    err = refused(tmp_path, capsys, ["--ceiling", str(ceiling), "--rows", f"drawn={drawn}"])
    assert f"episode {SEEDS[0]} drew 'cut_in' here and 'double' in" in err
    a = experience(tmp_path / "a", {})
    other = experience(tmp_path / "other", {}, families=[*FAMILIES[:3], "drift", *FAMILIES[4:]])  # the ceiling escaped episode 3
    err = refused(tmp_path, capsys, ["--ceiling", str(ceiling), "--rows", f"a={a}", f"other={other}"])
    assert f"row 'other': episode {SEEDS[3]} drew 'drift', in row 'a' 'cut_in'" in err


def test_a_missing_corrupt_or_non_reactive_calibration_and_a_corrupt_buffer_are_refused_naming_the_file(tmp_path, capsys):
    rows = experience(tmp_path / "a", {})
    missing = tmp_path / "none.json"
    assert f"{missing}: no such calibration file" in refused(tmp_path, capsys, ["--ceiling", str(missing), "--rows", f"a={rows}"])
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text('[{"family": ')
    assert f"{corrupt}: not a calibration JSON" in refused(tmp_path, capsys, ["--ceiling", str(corrupt), "--rows", f"a={rows}"])
    first_step = calibration(tmp_path / "first.json", reactive=None)
    assert "not a reacting driver's ceiling" in refused(tmp_path, capsys, ["--ceiling", str(first_step), "--rows", f"a={rows}"])
    old = tmp_path / "old.json"
    row = json.loads(calibration(old).read_text())[0]
    del row["escape_failed_families"]
    old.write_text(json.dumps([row]))
    assert "has no 'escape_failed_families'" in refused(tmp_path, capsys, ["--ceiling", str(old), "--rows", f"a={rows}"])
    ceiling = calibration(tmp_path / "cal.json")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "run.parquet").write_bytes(b"PAR1 not really")
    err = refused(tmp_path, capsys, ["--ceiling", str(ceiling), "--rows", f"broken={broken}"])
    assert str(broken / "run.parquet") in err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "no experience buffers (*.parquet) under" in refused(tmp_path, capsys, ["--ceiling", str(ceiling), "--rows", f"empty={empty}"])


def test_calibration_seeds_zero_to_n_are_plan_eval_seed_zeros_episodes():
    assert list(episode_seeds(0, 4)) == [0, 1, 2, 3]  # so a calibration without --seed compares with seed=0 rows
