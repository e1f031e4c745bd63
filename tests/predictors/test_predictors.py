import numpy as np
import pytest
import torch

from pipeline.data.windows import Windows
from pipeline.predictors import ArtifactError, load_predictor, save_predictor
from tests.conftest import make_predictor
from pipeline.predictors.evaluate import position_rmse_1step_m
from pipeline.predictors.trainer import train_predictor

MODELS = ("linreg", "fcn", "lstm")

W = 5


def linear_system(n: int, rng: np.random.Generator, agent: str) -> Windows:
    """Windows of a known linear system: constant-acceleration kinematics driven by commands."""
    dt = 0.05
    states = np.zeros((n, W, 6))
    states[:, :, 0] = rng.uniform(-50, 200, size=(n, 1)) + np.arange(W) * 1.0
    states[:, :, 1] = rng.uniform(0, 8, size=(n, 1))
    states[:, :, 2] = rng.uniform(10, 30, size=(n, W))
    states[:, :, 3] = rng.uniform(-2, 2, size=(n, W))
    states[:, :, 4:6] = rng.uniform(-3, 3, size=(n, W, 2))
    controls = rng.uniform(0, 1, size=(n, W, 3)) if agent == "cav" else None
    last = states[:, -1]
    accel = last[:, 4:6] + (2.0 * controls[:, -1, 0:2] - 1.0 if controls is not None else 0.0)
    vel = last[:, 2:4] + accel * dt
    target = np.concatenate([last[:, 0:2] + vel * dt, vel, accel], axis=1)
    return Windows(states, controls, None, target[:, None], np.arange(n), np.zeros(n, dtype=int))


@pytest.mark.parametrize("agent", ["cav", "hdv"])
def test_linreg_recovers_a_known_linear_system(agent):
    rng = np.random.default_rng(0)
    train, val = linear_system(2000, rng, agent), linear_system(300, rng, agent)
    pred = make_predictor("linreg", agent, W)
    hist = train_predictor(pred, train, val, epochs=60, batch_size=64, lr=1e-2, generator=torch.Generator().manual_seed(0), progress=False)
    assert hist.val_loss[-1] < 1e-3
    assert position_rmse_1step_m(pred, val) < 1e-3  # [m]


@pytest.mark.parametrize("kind", sorted(MODELS))
@pytest.mark.parametrize("agent", ["cav", "hdv"])
def test_shapes_of_predict_and_rollout(kind, agent):
    pred = make_predictor(kind, agent, W, hidden=16)
    states = np.random.default_rng(0).normal(size=(7, W, 6))
    controls = np.zeros((7, W, 3)) if agent == "cav" else None
    assert pred.predict(states, controls).shape == (7, 6)
    if agent == "cav":
        traj = pred.rollout(states, controls[:, :-1], np.zeros((7, 4, 3)))
    else:
        traj = pred.rollout(states, horizon=4)
    assert traj.shape == (7, 4, 6)
    with pytest.raises(ValueError, match="expects states"):
        pred.predict(states[:, :3], None if controls is None else controls[:, :3])


def test_rollout_step_one_equals_predict():
    pred = make_predictor("fcn", "cav", W, hidden=16)
    rng = np.random.default_rng(1)
    states, controls = rng.normal(size=(3, W, 6)), rng.uniform(size=(3, W, 3))
    traj = pred.rollout(states, controls[:, :-1], controls[:, -1:])
    # the rollout's numpy path is float64, the torch net float32
    np.testing.assert_allclose(traj[:, 0], pred.predict(states, controls), rtol=1e-5, atol=1e-6)


def test_prediction_is_translation_invariant():
    pred = make_predictor("linreg", "hdv", W)
    torch.nn.init.normal_(pred.net.linear.weight)
    states = np.random.default_rng(2).normal(size=(4, W, 6))
    shifted = states.copy()
    shifted[:, :, 0] += 123.0
    np.testing.assert_allclose(pred.predict(shifted)[:, 0] - 123.0, pred.predict(states)[:, 0], atol=1e-9)


def test_artifact_round_trip_and_mismatches_refused(tmp_path):
    pred = make_predictor("lstm", "cav", W, hidden=8)
    path = save_predictor(pred, tmp_path / "cav.pt", meta={"seed": 1})
    back = load_predictor(path, agent="cav", window=W, kind="lstm")
    states, controls = np.ones((2, W, 6)), np.ones((2, W, 3))
    np.testing.assert_allclose(back.predict(states, controls), pred.predict(states, controls))
    with pytest.raises(ArtifactError, match=r"cav\.pt.*window"):
        load_predictor(path, agent="cav", window=3)
    with pytest.raises(ArtifactError, match=r"cav\.pt.*agent"):
        load_predictor(path, agent="hdv")
    with pytest.raises(ArtifactError, match=r"cav\.pt.*kind"):
        load_predictor(path, agent="cav", kind="fcn")


def test_missing_and_corrupt_artifacts_are_named(tmp_path):
    with pytest.raises(ArtifactError, match=r"nope\.pt.*train_predictors"):
        load_predictor(tmp_path / "nope.pt", agent="cav")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(ArtifactError, match=r"bad\.pt.*corrupt"):
        load_predictor(bad, agent="cav")


@pytest.mark.parametrize("kind", sorted(MODELS))
def test_fast_stepper_equals_torch_forward(kind):
    pred = make_predictor(kind, "cav", W, hidden=16)
    rng = np.random.default_rng(3)
    pred.fit_normaliser(rng.normal(size=(50, W, 6)) * 5, rng.uniform(size=(50, W, 3)), rng.normal(size=(50, 6)))
    states, controls = rng.normal(size=(9, W, 6)) * 5, rng.uniform(size=(9, W, 3))
    np.testing.assert_allclose(pred.stepper()(states, controls), pred.predict(states, controls), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("agent", ["cav", "hdv"])
@pytest.mark.parametrize("kind", ["linreg", "fcn"])
def test_buffered_rollout_equals_stepping_window_by_window_bit_for_bit(kind, agent):
    """`NumpyChain.rollout` (one buffer, each state normalised once) gives the very numbers of
    the plain loop: one `stepper()` step per horizon step, the window and its commands re-stacked
    from the predictions (the planner's hot loop before the buffer)."""
    from pipeline.predictors.predictor import NumpyChain

    pred = make_predictor(kind, agent, W, hidden=16)
    rng = np.random.default_rng(4)
    cav = agent == "cav"
    pred.fit_normaliser(rng.normal(size=(50, W, 6)) * 5, rng.uniform(size=(50, W, 3)) if cav else None, rng.normal(size=(50, 6)))
    step = pred.stepper()
    assert isinstance(step, NumpyChain)
    states = rng.normal(size=(7, W, 6)) * 5
    past, future = (rng.uniform(size=(7, W - 1, 3)), rng.uniform(size=(7, 12, 3))) if cav else (None, None)
    fast = pred.rollout(states, past, future, horizon=None if cav else 12, step=step)
    s, c_hist, loop = states, past, []
    for k in range(12):
        c = np.concatenate([c_hist, future[:, k : k + 1]], axis=1) if cav else None
        loop.append(step(s, c))
        s = np.concatenate([s[:, 1:], loop[-1][:, None]], axis=1)
        c_hist = c[:, 1:] if cav else None
    np.testing.assert_array_equal(fast, np.stack(loop, axis=1))
