import numpy as np
import pytest

from pipeline.collect import RandomPolicy, run_episodes
from pipeline.data.recorder import EpisodeRecorder
from pipeline.data.windows import build_windows, split_by_episode
from pipeline.sim.config import ScenarioConfig


@pytest.fixture(scope="module")
def frame():
    rec = EpisodeRecorder()
    run_episodes(ScenarioConfig(), RandomPolicy(np.random.default_rng(1)), [5, 6], recorder=rec, progress=False)
    return rec.frame()


def test_cav_windows_align_states_commands_and_targets(frame):
    w = build_windows(frame, 5, "cav")
    cav = frame[frame["role"] == "cav"]
    ep0 = cav[cav["episode"] == 0].sort_values("step")
    states = ep0[["x", "y", "vx", "vy", "ax", "ay"]].to_numpy()
    controls = ep0[["throttle", "steering", "brake"]].to_numpy()
    n0 = len(ep0) - 1
    assert (w.episode == 0).sum() == n0
    t = 7
    i = np.flatnonzero((w.episode == 0) & (w.step == t))[0]
    np.testing.assert_array_equal(w.states[i], states[t - 4 : t + 1])
    np.testing.assert_array_equal(w.controls[i], controls[t - 4 : t + 1])
    np.testing.assert_array_equal(w.target[i], states[t + 1])
    # at the start the window repeats step 0
    j = np.flatnonzero((w.episode == 0) & (w.step == 1))[0]
    np.testing.assert_array_equal(w.states[j, :4], np.repeat(states[:1], 4, axis=0))
    np.testing.assert_array_equal(w.controls[j, :3], 0.0)  # no commands before the first action
    np.testing.assert_array_equal(w.controls[j, 3:], controls[0:2])


def test_hdv_windows_have_no_commands_and_cover_three_vehicles(frame):
    w = build_windows(frame, 5, "hdv")
    steps = frame[frame["role"] == "cav"].groupby("episode").size() - 1
    assert w.controls is None
    assert len(w) == 3 * steps.sum()


def test_horizon_windows_give_future_commands(frame):
    w = build_windows(frame, 5, "cav", horizon=3)
    w1 = build_windows(frame, 5, "cav")
    i = np.flatnonzero((w.episode == 0) & (w.step == 6))[0]
    j = np.flatnonzero((w1.episode == 0) & (w1.step == 6))[0]
    np.testing.assert_array_equal(w.future_controls[i, 0], w1.controls[j, -1])
    assert w.targets.shape[1:] == (3, 6)


def test_split_is_by_whole_episode(frame):
    w = build_windows(frame, 5, "hdv")
    train, val = split_by_episode(w, 0.5, np.random.default_rng(0))
    assert len(train) == 1 and len(val) == 1 and set(train).isdisjoint(val)
