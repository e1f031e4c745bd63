"""benchmarks.decision_time: every decision timed in several runs of the same episodes, the least
of each decision's times beside each run's, and a run that decides otherwise refused."""

import numpy as np
import pytest

import pipeline.evaluation
from benchmarks import decision_time
from tests.benchmarks.pages import published


def common(trained, pair=None) -> list[str]:
    return [f"predictor.artifact={pair or trained / 'outputs/models/linreg'}", "predictor=linreg", "episodes=1", "speed=15", "n=5", "h=3",
            f"paths.data_dir={trained / 'data'}", f"paths.output_dir={trained / 'outputs'}"]  # fmt: skip


def test_the_page_has_every_row_with_each_run_and_the_least_of_each_decision(trained, tmp_path, capsys):
    argv = ["--rows", "default=", "short=h=2", "--repeats", "2", "--page", "times", "--results-dir", str(tmp_path), "--", *common(trained)]
    decision_time.main(argv)
    page = published(tmp_path, "times", "benchmarks.decision_time", argv)
    rows = [line for line in page.splitlines() if line.startswith("| default |") or line.startswith("| short |")]
    assert len(rows) == 2
    assert (tmp_path / "times_tail.png").stat().st_size > 0
    printed = capsys.readouterr().out
    assert printed.count("repeat 0, ") == 2 and printed.count("repeat 1, ") == 2
    assert "default: p99 of each decision's least time <= 20 ms" in printed and "| default |" in printed


def test_the_least_time_is_each_decisions_minimum_and_the_reference_ratio_is_one():
    row = decision_time.Row("a", [], runs=[np.array([5.0, 9.0, 30.0, 6.0]), np.array([7.0, 8.0, 10.0, 40.0])], busy_cores=[1.0, 1.0],
                            outcomes=[True], evaluations=None)  # fmt: skip
    other = decision_time.Row("b", [], runs=[np.array([10.0, 18.0, 20.0, 12.0])] * 2, busy_cores=[1.0, 1.0], outcomes=[False], evaluations=3.0)
    np.testing.assert_array_equal(row.least(), [5.0, 8.0, 10.0, 6.0])
    results = decision_time.summary([row, other], "a")
    assert results[0]["least_p99_ratio"] == 1.0 and results[0]["run_p99_ratio"] == 1.0
    assert results[0]["least_p99"] < min(results[0]["run_p99"])  # the bursts of either run are not the other's
    assert results[1]["least_p99_ratio"] == pytest.approx(np.percentile([10, 18, 20, 12], 99) / np.percentile([5, 8, 10, 6], 99))
    assert results[1]["success"] == 0.0


def test_a_repeat_that_decides_otherwise_is_refused_by_row_and_repeat(trained, monkeypatch):
    real, calls = pipeline.evaluation.run_share, []

    def run_share(*args, **kwargs):  # the second run of the row takes another action at its first decision
        share = real(*args, **kwargs)
        calls.append(1)
        if len(calls) == 2:
            first = share.transitions.index[share.transitions["role"] == "cav"][0]
            share.transitions.loc[first, "action"] = (share.transitions.loc[first, "action"] + 1) % 9
        return share

    monkeypatch.setattr(pipeline.evaluation, "run_share", run_share)
    with pytest.raises(SystemExit, match=r"--rows default: repeat 1 made other decisions than repeat 0"):
        decision_time.main(["--rows", "default=", "--repeats", "2", "--", *common(trained)])


@pytest.mark.parametrize(
    "rows, message",
    [(["default=", "bad=planner.optimizer.n=0"], r"--rows bad: planner\.optimizer\.n: must be positive"),
     (["default=", "bad=+planner.no_such_key=1"], r"--rows bad: .*no_such_key")],
    ids=["bad-value", "unknown-key"],
)  # fmt: skip
def test_a_bad_row_is_refused_by_name_before_any_episode(trained, monkeypatch, rows, message):
    monkeypatch.setattr(pipeline.evaluation, "run_share", lambda *a, **k: pytest.fail("an episode ran"))
    with pytest.raises(SystemExit, match=message):
        decision_time.main(["--rows", *rows, "--repeats", "2", "--", *common(trained)])


def test_a_missing_pair_is_refused_by_folder_before_any_episode(trained, monkeypatch, tmp_path):
    monkeypatch.setattr(pipeline.evaluation, "run_share", lambda *a, **k: pytest.fail("an episode ran"))
    with pytest.raises(SystemExit, match=f"{tmp_path / 'nothing'}: no such model folder"):
        decision_time.main(["--rows", "default=", "--", *common(trained, pair=tmp_path / "nothing")])


@pytest.mark.parametrize(
    "argv, message",
    [(["--rows", "a=", "--repeats", "1"], "--repeats: at least 2"), (["--rows", "a=", "a=h=2"], "'a' given twice"),
     (["--rows", "a=", "--reference", "b"], "--reference: 'b' is not one of the rows"), (["--rows", "=h=2"], "expected NAME=OVERRIDES")],
    ids=["one-repeat", "twice", "no-such-reference", "no-name"],
)  # fmt: skip
def test_bad_arguments_are_usage_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        decision_time.main(argv)
    assert exit_.value.code == 2 and message in capsys.readouterr().err
