"""The rollout loss (`predictor.loss_steps`): its windows, its agreement with the planner's own
rollout, and its one-step case."""

import numpy as np
import pytest
import torch

from pipeline.collect import RandomPolicy, run_episodes
from pipeline.data.recorder import EpisodeRecorder
from pipeline.data.windows import build_windows
from pipeline.predictors.ensemble import EnsemblePredictor
from pipeline.predictors.trainer import RolloutBatch, member_loss, rollout_loss, train_predictor
from pipeline.sim.config import ScenarioConfig
from tests.conftest import make_predictor

W, K = 5, 6


@pytest.fixture(scope="module")
def frame():
    rec = EpisodeRecorder()
    run_episodes(ScenarioConfig(), RandomPolicy(np.random.default_rng(2)), [3, 4], recorder=rec, progress=False)
    return rec.frame()


@pytest.mark.parametrize("agent", ["cav", "hdv"])
def test_partial_windows_keep_every_one_step_sample_and_mark_the_missing_targets(frame, agent):
    one = build_windows(frame, W, agent)
    part = build_windows(frame, W, agent, horizon=K, partial=True)
    full = build_windows(frame, W, agent, horizon=K)
    # the same samples as the one-step windows, in the same order, with the same next state
    np.testing.assert_array_equal(part.states, one.states)
    np.testing.assert_array_equal(part.target, one.target)
    assert part.targets.shape[1] == K and len(full) < len(part)
    # a sample with j more samples after it in its run (consecutive steps) has j + 1 targets
    more = np.zeros(len(one), dtype=int)
    for i in range(len(one) - 2, -1, -1):
        if one.episode[i + 1] == one.episode[i] and one.step[i + 1] == one.step[i] + 1:
            more[i] = more[i + 1] + 1
    np.testing.assert_array_equal(part.valid.sum(axis=1), np.minimum(more + 1, K))
    # where every target exists, they are the full-horizon windows' targets
    whole = part.valid.all(axis=1)
    assert whole.sum() == len(full)
    np.testing.assert_array_equal(part.targets[whole], full.targets)
    if agent == "cav":
        np.testing.assert_array_equal(part.future_controls[whole], full.future_controls)


def fitted(kind, agent, frame):
    """A predictor trained briefly on one step (an untrained one's rollouts diverge, and then
    float32 against float64 is all that is compared)."""
    torch.manual_seed(0)
    pred = make_predictor(kind, agent, W, hidden=16)
    w = build_windows(frame, W, agent, horizon=K, partial=True)
    train_predictor(pred, w, w, epochs=5, batch_size=64, lr=3e-3, generator=torch.Generator().manual_seed(0), progress=False)
    return pred.eval(), w


@pytest.mark.parametrize("kind", ["linreg", "fcn", "lstm"])
@pytest.mark.parametrize("agent", ["cav", "hdv"])
def test_rollout_loss_is_the_scaled_error_of_the_planners_rollout(frame, kind, agent):
    """The loss's rollout is the one the planner scores plans with (`Predictor.rollout`: numpy
    for linreg and fcn, torch stepping for the lstm):
    the mean squared error of X[t+k] in units of the one-step delta's scale, over the targets
    that exist. A shifted command or target would break the equality."""
    pred, w = fitted(kind, agent, frame)
    with torch.no_grad():
        loss = rollout_loss(pred, pred.net, RolloutBatch.of(w, K), torch.arange(len(w)))
    past = None if w.controls is None else w.controls[:, :-1]  # C[t-w+1..t-1]; C[t] is future_controls[:, 0]
    roll = pred.rollout(w.states, past, w.future_controls, horizon=K)
    err = ((roll - w.targets) / pred.out_std.numpy()) ** 2
    expected = (err.mean(axis=2) * w.valid).sum() / w.valid.sum()
    assert float(loss) == pytest.approx(expected, rel=1e-4)


@pytest.mark.parametrize("probabilistic", [False, True])
def test_one_step_rollout_loss_is_the_one_step_loss(frame, probabilistic):
    torch.manual_seed(0)
    net = {"_target_": "pipeline.predictors.models.FCN", "hidden": 16}
    pred = EnsemblePredictor("ensemble-fcn", "cav", W, net, members=2, probabilistic=probabilistic)
    w = build_windows(frame, W, "cav", horizon=K, partial=True)
    pred.fit_normaliser(w.states, w.controls, w.target)
    idx = torch.arange(len(w))
    s, c = torch.as_tensor(w.states), torch.as_tensor(w.controls)
    x, y = pred.normalised_inputs(s, c), pred.normalised_targets(s, torch.as_tensor(w.target)).float()
    member = pred.net.members[1]
    with torch.no_grad():
        assert float(rollout_loss(pred, member, RolloutBatch.of(w, 1), idx)) == pytest.approx(float(member_loss(member, x, y)), rel=1e-6)


def test_rollout_loss_needs_windows_with_that_many_targets(frame):
    w = build_windows(frame, W, "hdv", horizon=2)
    pred = make_predictor("linreg", "hdv", W)
    with pytest.raises(ValueError, match="rollout loss over 4 steps needs windows with 4 targets, got 2"):
        train_predictor(pred, w, w, epochs=1, batch_size=64, lr=1e-2, generator=torch.Generator(), loss_steps=4, progress=False)
