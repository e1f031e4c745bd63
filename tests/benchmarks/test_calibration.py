"""benchmarks/calibration.py: the escape search split into seed chunks is merged back into the
right cells, in seed order."""

import re

import pytest

from benchmarks import calibration
from pipeline.collect import episode_seeds
from pipeline.planning import search
from tests.benchmarks.pages import published


def test_chunked_escape_search_is_merged_back_per_cell(monkeypatch):
    delays = set()

    def fake_escapes(env, seed, reactive_delay_s=None):  # side_left fails seeds 1 and 4, cut_in seed 3
        delays.add(reactive_delay_s)
        return seed not in ({1, 4} if env.family_name == "side_left" else {3})

    real_env = search.CrashImminentEnv

    def env_of(config):
        env = real_env(config=config)
        env.family_name = config["family"]
        return env

    monkeypatch.setattr(search, "escapes", fake_escapes)
    monkeypatch.setattr(search, "CrashImminentEnv", lambda config: env_of(config))
    rows = calibration.cells([("side_left", 20), ("cut_in", 20)], n_seeds=5, jobs=1, chunk=2)
    assert [(r["family"], r["speed"]) for r in rows] == [("side_left", 20), ("cut_in", 20)]
    assert rows[0]["escape_failed_seeds"] == [1, 4] and rows[0]["escape_rate"] == 0.6
    assert rows[1]["escape_failed_seeds"] == [3] and rows[1]["escape_rate"] == 0.8
    assert all(r["keep_crash_rate"] == 1.0 and r["escape_seeds"] == 5 for r in rows)
    assert delays == {None} and all(r["reactive_delay_s"] is None for r in rows)
    reactive = calibration.cells([("cut_in", 20)], n_seeds=2, jobs=1, chunk=2, reactive_delay_s=0.5)
    assert delays == {None, 0.5} and reactive[0]["reactive_delay_s"] == 0.5  # --reactive reaches every search


def test_the_page_names_its_command_and_holds_one_row_a_cell_with_intervals(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(search, "escapes", lambda env, seed, reactive_delay_s=None: seed != 1)
    argv = ["--families", "cut_in", "drift", "--speeds", "20", "--seeds", "2", "--jobs", "1",
            "--out", str(tmp_path / "cal.json"), "--page", "cal", "--results-dir", str(tmp_path)]  # fmt: skip
    calibration.main(argv)
    page = published(tmp_path, "cal", "benchmarks.calibration", argv)
    rows = re.findall(r"^\| (\w+) \| 20 \| (.+?) \| (.+?) \| (.+?) \|$", page, re.M)
    assert [r[0] for r in rows] == ["cut_in", "drift"]
    for _, keep, escape, failed in rows:  # keep/keep crashes in both seeds; the fake search fails seed 1
        assert keep.startswith("100% (") and keep.endswith(" of 2")
        assert escape.startswith("50% (") and escape.endswith(" of 2") and failed == "1"
    assert f"results page: {tmp_path / 'cal.md'}" in capsys.readouterr().out


def test_escape_seeds_beyond_the_seeds_are_refused_before_any_run(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(calibration, "cells", lambda *a, **k: pytest.fail("ran before the arguments were checked"))
    with pytest.raises(SystemExit) as exit_:
        calibration.main(["--seeds", "5", "--escape-seeds", "6", "--page", "cal", "--results-dir", str(tmp_path)])
    assert exit_.value.code == 2 and "--escape-seeds in [0, --seeds], got 5 and 6" in capsys.readouterr().err
    assert not (tmp_path / "cal.md").exists()


def test_seed_calibrates_the_episodes_plan_eval_runs_and_names_the_family_mixed_drew(tmp_path, monkeypatch, capsys):
    searched = []

    def fake_escapes(env, seed, reactive_delay_s=None):
        searched.append(seed)
        env.reset(seed=seed)
        return env.family != "double"

    monkeypatch.setattr(search, "escapes", fake_escapes)
    argv = ["--families", "mixed", "--speeds", "25", "--seeds", "8", "--seed", "6", "--reactive", "0", "--jobs", "1",
            "--out", str(tmp_path / "cal.json"), "--page", "cal", "--results-dir", str(tmp_path)]  # fmt: skip
    calibration.main(argv)
    assert sorted(searched) == [int(s) for s in episode_seeds(6, 8)]  # plan_eval seed=6's reset seeds, not 0..7
    doubles = [seed for seed in searched if drawn(seed) == "double"]
    assert doubles, "no double among the seeds: the check below would pass vacuously"
    page = published(tmp_path, "cal", "benchmarks.calibration", argv)
    row = re.search(r"^\| mixed \| 25 \| .+? \| .+? \| (.+?) \|$", page, re.M).group(1)
    assert row == ", ".join(f"{seed} (double)" for seed in sorted(doubles))
    assert "The 8 episodes plan_eval runs with seed=6" in page


def drawn(seed: int) -> str:
    env = search.CrashImminentEnv(config={"family": "mixed", "speed": 25})
    env.reset(seed=seed)
    return env.family


def test_a_negative_seed_is_refused_before_any_run(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(calibration, "cells", lambda *a, **k: pytest.fail("ran before the arguments were checked"))
    with pytest.raises(SystemExit) as exit_:
        calibration.main(["--seed", "-1", "--page", "cal", "--results-dir", str(tmp_path)])
    assert exit_.value.code == 2 and "--seed: must be >= 0, got -1" in capsys.readouterr().err
    assert not (tmp_path / "cal.md").exists()
