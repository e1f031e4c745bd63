"""benchmarks.predictor_errors: a pair's open-loop position error per vehicle role and horizon."""

import json

import numpy as np
import pytest

from benchmarks import predictor_errors
from pipeline.data.buffer import read_buffer
from pipeline.data.windows import build_windows
from pipeline.predictors.artifact import load_pair
from pipeline.predictors.evaluate import rollout_position_error_m
from tests.benchmarks.pages import published

WINDOW = 5


@pytest.fixture
def pair_and_frame(trained):
    pair = trained / "outputs/models/linreg"
    return pair, load_pair(pair, window=WINDOW), read_buffer(trained / "data/warmup.parquet")


def test_the_roles_split_the_pooled_hdv_error_without_losing_or_mixing_a_sample(pair_and_frame):
    _, (f_cav, f_hdv), frame = pair_and_frame
    errors = predictor_errors.role_errors(f_cav, f_hdv, frame, WINDOW, (1, 5))
    roles = [a for a in predictor_errors.AGENTS[1:] if (a, 1) in errors]
    assert roles == [r for r in predictor_errors.AGENTS[1:] if (frame["role"] == r).any()] and len(roles) >= 2
    for horizon in (1, 5):
        pooled = build_windows(frame, WINDOW, "hdv", horizon=horizon)
        assert sum(errors[r, horizon][1] for r in roles) == len(pooled)
        weighted = sum(errors[r, horizon][0] * errors[r, horizon][1] for r in roles) / len(pooled)
        assert weighted == pytest.approx(rollout_position_error_m(f_hdv, pooled), rel=1e-9)
        assert errors["cav", horizon] == (pytest.approx(rollout_position_error_m(f_cav, build_windows(frame, WINDOW, "cav", horizon=horizon))),
                                          len(build_windows(frame, WINDOW, "cav", horizon=horizon)))  # fmt: skip


def test_a_role_error_is_that_vehicles_own_rollout(pair_and_frame):
    """The at-fault HDV's H-step error, rolled out by hand from its own rows only."""
    _, (f_cav, f_hdv), frame = pair_and_frame
    horizon = 5
    got, samples = predictor_errors.role_errors(f_cav, f_hdv, frame, WINDOW, (horizon,))["at_fault", horizon]
    errors = []
    for _, rows in frame[frame["role"] == "at_fault"].groupby("episode"):
        xs = rows.sort_values("step")[["x", "y", "vx", "vy", "ax", "ay"]].to_numpy()
        for t in range(len(xs) - horizon):
            history = xs[np.maximum(np.arange(t - WINDOW + 1, t + 1), 0)]  # the first state repeated before the start
            end = f_hdv.rollout(history[None], horizon=horizon)[0, -1, :2]
            errors.append(np.linalg.norm(end - xs[t + horizon, :2]))
    assert samples == len(errors) > 0
    assert got == pytest.approx(float(np.mean(errors)), rel=1e-9)


def test_a_horizon_longer_than_every_episode_has_no_figure(pair_and_frame):
    _, (f_cav, f_hdv), frame = pair_and_frame
    longest = int(frame.groupby("episode")["step"].nunique().max())
    assert predictor_errors.role_errors(f_cav, f_hdv, frame, WINDOW, (longest,))["cav", longest] == (None, 0)


def test_the_page_names_its_command_and_every_pair(trained, tmp_path, capsys):
    pair, buffers = trained / "outputs/models/linreg", trained / "data"
    argv = ["--pairs", f"a={pair}", f"b={pair}", "--buffers", str(buffers), "--horizons", "5", "1", "--results-dir", str(tmp_path / "pages"),
            "--page", "errors"]  # fmt: skip
    predictor_errors.main(argv)
    page = published(tmp_path / "pages", "errors", "benchmarks.predictor_errors", argv)
    assert "| 1 (0.05 s) [m] | 5 (0.25 s) [m] |" in page  # horizons sorted, in steps and seconds
    rows = [line for line in page.splitlines() if line.startswith("| a |") or line.startswith("| b |")]
    assert [r.split("|")[2].strip() for r in rows[: len(rows) // 2]] == ["cav", "at_fault", "lead", "follower"]
    assert rows[: len(rows) // 2] == [r.replace("| b |", "| a |", 1) for r in rows[len(rows) // 2 :]]  # the same pair: the same figures
    assert (tmp_path / "pages/errors.png").stat().st_size > 0
    assert "history windows a: 5, b: 5" in page


@pytest.mark.parametrize("case", ["page", "buffers", "corrupt", "window", "pair"])
def test_bad_input_is_refused_by_name_before_any_page(trained, tmp_path, case, capsys):
    pair, buffers, page = trained / "outputs/models/linreg", trained / "data", "errors"
    if case == "page":
        page = "sub/errors"
    elif case == "buffers":
        buffers = tmp_path / "nowhere"
    elif case == "corrupt":
        buffers = tmp_path / "bad.parquet"
        buffers.write_bytes(b"not parquet")
    elif case == "window":
        manifest = pair / "manifest.json"
        manifest.write_text(json.dumps({**json.loads(manifest.read_text()), "window": "5"}))
    elif case == "pair":
        pair = tmp_path / "no-pair"
    with pytest.raises(SystemExit) as exit_:
        predictor_errors.main(["--pairs", f"a={pair}", "--buffers", str(buffers), "--results-dir", str(tmp_path / "pages"), "--page", page])
    assert exit_.value.code not in (0, None)
    expected = {"page": "--page", "buffers": str(buffers), "corrupt": str(buffers), "window": "the pair's window is '5', not a positive integer", "pair": str(pair)}[case]
    assert expected in capsys.readouterr().err
    assert not (tmp_path / "pages").exists()
