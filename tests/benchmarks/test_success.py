"""benchmarks/success.py: a cell's metrics are kept in `--cache` and a rerun takes them from there
instead of running the cell again (an interrupted run resumes); another models folder or other
settings are another cell."""

import json
import sys
from pathlib import Path

import pytest

import benchmarks.success as sb


def test_a_cached_cell_is_not_run_again(tmp_path, monkeypatch):
    import benchmarks.stage_runs as stage_runs

    runs = []

    def fake_evaluate(overrides, models):
        runs.append(overrides)
        return {"success_rate": 0.5, "successes": 1, "episodes": 2}

    monkeypatch.setattr(stage_runs, "evaluate_plan", fake_evaluate)
    cache = tmp_path / "cache"
    first = sb.cell("noop", 25.0, 2, tmp_path / "models", "side_left", cache)
    assert len(runs) == 1 and first["success_rate"] == 0.5
    kept = list(cache.glob("*.json"))
    assert len(kept) == 1 and json.loads(kept[0].read_text())["planner"] == "noop"
    again = sb.cell("noop", 25.0, 2, tmp_path / "models", "side_left", cache)
    assert len(runs) == 1 and again == json.loads(json.dumps(first))  # from the cache, not run
    sb.cell("noop", 25.0, 2, tmp_path / "other-models", "side_left", cache)  # another pair: another cell
    sb.cell("noop", 20.0, 2, tmp_path / "models", "side_left", cache)
    assert len(runs) == 3 and len(list(cache.glob("*.json"))) == 3


def test_without_a_cache_every_call_runs(tmp_path, monkeypatch):
    import benchmarks.stage_runs as stage_runs

    runs = []
    monkeypatch.setattr(stage_runs, "evaluate_plan", lambda overrides, models: runs.append(1) or {"success_rate": 1.0})
    sb.cell("noop", 25.0, 1, tmp_path, "side_left")
    sb.cell("noop", 25.0, 1, tmp_path, "side_left")
    assert len(runs) == 2 and not list(tmp_path.glob("**/*.json"))


def test_a_crash_while_writing_leaves_no_cached_cell(tmp_path, monkeypatch):
    import benchmarks.stage_runs as stage_runs

    monkeypatch.setattr(stage_runs, "evaluate_plan", lambda overrides, models: {"success_rate": 1.0})

    def broken(self, text):
        Path(self).write_bytes(b'{"success_ra')  # half a file, then the crash
        raise OSError("disk full")

    monkeypatch.setattr(Path, "write_text", broken)
    cache = tmp_path / "cache"
    with pytest.raises(OSError, match="disk full"):
        sb.cell("noop", 25.0, 1, tmp_path, "side_left", cache)
    monkeypatch.undo()
    assert not list(cache.glob("*.json"))  # nothing a rerun would take for a result


def test_a_corrupt_cached_cell_is_refused_naming_the_file(tmp_path, monkeypatch):
    import benchmarks.stage_runs as stage_runs

    monkeypatch.setattr(stage_runs, "evaluate_plan", lambda overrides, models: {"success_rate": 1.0})
    cache = tmp_path / "cache"
    sb.cell("noop", 25.0, 1, tmp_path, "side_left", cache)
    (kept,) = cache.glob("*.json")
    kept.write_text('{"success_ra')
    with pytest.raises(ValueError, match=f"--cache: {kept}"):
        sb.cell("noop", 25.0, 1, tmp_path, "side_left", cache)


def test_a_cache_that_is_a_file_is_refused_before_any_cell(tmp_path, monkeypatch):
    from pipeline.io import OutputError

    blocker = tmp_path / "cache"
    blocker.write_text("")
    monkeypatch.setattr(sb, "train_models", lambda workdir: pytest.fail("work started before the check"))
    monkeypatch.setattr(sys, "argv", ["success.py", "--cache", str(blocker)])
    with pytest.raises(OutputError, match="--cache"):
        sb.main()
