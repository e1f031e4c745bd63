"""Ensembles (`predictor=ensemble`): bootstrapped members, Gaussian heads, PETS propagation
(`rollout_particles` with expectation / ts1 / tsinf), artifacts, config, and the stages."""

import copy
import json

import numpy as np
import pytest
import torch

from pipeline.config import validate
from pipeline.errors import ConfigError
from pipeline.planning.dynamics import LearnedDynamics, Scene
from pipeline.predictors import ArtifactError, load_pair, save_pair
from pipeline.predictors.artifact import check_pair
from pipeline.predictors.ensemble import EnsemblePredictor
from pipeline.predictors.evaluate import calibration
from pipeline.predictors.trainer import train_predictor
from tests.predictors.test_predictors import linear_system

W = 5
NETS = {
    "linreg": {"_target_": "pipeline.predictors.models.LinReg"},
    "fcn": {"_target_": "pipeline.predictors.models.FCN", "hidden": 16},
    "lstm": {"_target_": "pipeline.predictors.models.LSTM", "hidden": 8},
}


def noisy_system(n: int, rng: np.random.Generator, agent: str, noise: float = 0.02):
    w = linear_system(n, rng, agent)
    w.target[:] += rng.normal(0.0, noise, w.target.shape)
    return w


def trained(base: str, agent: str, *, members: int = 3, probabilistic: bool = False, epochs: int = 8, seed: int = 0):
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)  # the members' initial weights (as `pipeline.training.fit_agents`)
    pred = EnsemblePredictor("ensemble", agent, W, NETS[base], members=members, probabilistic=probabilistic)
    train, val = noisy_system(400, rng, agent), noisy_system(100, rng, agent)
    train_predictor(pred, train, val, epochs=epochs, batch_size=64, lr=1e-2, generator=torch.Generator().manual_seed(seed), progress=False)
    return pred.eval(), val


def inputs(agent: str, b: int, horizon: int, seed: int = 1) -> dict:
    rng = np.random.default_rng(seed)
    w = linear_system(b, rng, agent)
    if agent == "hdv":
        return {"states": w.states, "horizon": horizon}
    return {"states": w.states, "past_controls": w.controls[:, 1:], "future_controls": rng.uniform(size=(b, horizon, 3))}


def test_members_differ_through_their_bootstraps():
    rng = np.random.default_rng(0)
    pred = EnsemblePredictor("ensemble", "hdv", W, NETS["linreg"], members=3)
    for member in pred.net.members[1:]:  # the same initial weights: only the bootstrap differs
        member.load_state_dict(pred.net.members[0].state_dict())
    train, val = noisy_system(300, rng, "hdv", noise=0.2), noisy_system(50, rng, "hdv")
    train_predictor(pred, train, val, epochs=20, batch_size=64, lr=1e-2, generator=torch.Generator().manual_seed(0), progress=False)
    weights = [m.linear.weight.detach().clone() for m in pred.net.members]
    for a in range(3):
        for b in range(a + 1, 3):
            assert not torch.allclose(weights[a], weights[b], atol=1e-4)
    # the expectation is the mean of the members' predictions
    states = val.states[:4]
    with torch.no_grad():
        x = pred.normalised_inputs(torch.as_tensor(states), None)
        means, _ = pred.net.members_forward(x)
        expectation = pred.net(x)
    np.testing.assert_allclose(expectation.numpy(), means.mean(0).numpy(), rtol=1e-6)


def test_training_is_seeded():
    a, _ = trained("linreg", "cav", epochs=2, seed=3)
    b, _ = trained("linreg", "cav", epochs=2, seed=3)
    for (k, va), vb in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.equal(va, vb), k


def test_a_probabilistic_head_is_bounded_and_the_variance_grows_off_the_data():
    pred, val = trained("fcn", "hdv", probabilistic=True, epochs=15)
    near_mean, near_var = pred.predictive(val.states)
    far = val.states.copy()
    far[:, :, 2:] *= 8.0  # velocities and accelerations far outside the training range
    far_mean, far_var = pred.predictive(far)
    assert np.mean(np.sqrt(far_var)) > 3 * np.mean(np.sqrt(near_var))
    with torch.no_grad():
        x = pred.normalised_inputs(torch.as_tensor(far), None)
        for member in pred.net.members:
            _, logvar = member(x)
            slack = 1e-3  # the soft clamp overshoots its bounds by about exp(-(max - min))
            assert (logvar <= member.max_logvar + slack).all() and (logvar >= member.min_logvar - slack).all()
            assert (member.min_logvar < member.max_logvar).all()


@pytest.mark.parametrize("base", sorted(NETS))
@pytest.mark.parametrize("agent", ["cav", "hdv"])
@pytest.mark.parametrize("probabilistic", [False, True])
def test_rollout_particles_shapes(base, agent, probabilistic):
    pred = EnsemblePredictor("ensemble", agent, W, NETS[base], members=3, probabilistic=probabilistic).eval()
    args = inputs(agent, b=4, horizon=3)
    expect = pred.rollout_particles(**args, particles=6, propagation="expectation")
    assert expect.shape == (1, 4, 3, 6)  # the expectation: one future
    np.testing.assert_allclose(expect[0], pred.rollout(**args), rtol=1e-6)
    for propagation in ("ts1", "tsinf"):
        out = pred.rollout_particles(**args, particles=6, propagation=propagation, rng=np.random.default_rng(0))
        assert out.shape == (6, 4, 3, 6) and np.isfinite(out).all()
    with pytest.raises(ValueError, match="rng"):
        pred.rollout_particles(**args, particles=2, propagation="ts1")
    with pytest.raises(ValueError, match="propagation"):
        pred.rollout_particles(**args, particles=2, propagation="ts2", rng=np.random.default_rng(0))


def test_learned_dynamics_pairs_ensemble_particles_for_the_cav_and_the_hdvs():
    f_cav = EnsemblePredictor("ensemble", "cav", W, NETS["linreg"], members=3, probabilistic=True).eval()
    f_hdv = EnsemblePredictor("ensemble", "hdv", W, NETS["linreg"], members=3, probabilistic=True).eval()
    history = np.zeros((W, 4, 9))
    history[:, :, 0] = np.arange(4) * 10.0 + np.arange(W)[:, None]
    history[:, :, 2] = 20.0
    from pipeline.sim.config import ScenarioConfig

    dyn = LearnedDynamics(f_cav, f_hdv, ScenarioConfig(), rng=np.random.default_rng(0), particles=4, propagation="ts1")
    dyn.prepare(Scene(history=history, edges_y=(-2.0, 10.0)))
    out = dyn.rollout(np.zeros((7, 3), dtype=int))
    assert out.states.shape == (4, 7, 3, 4, 6)  # (P, B, H, V, 6): the CAV and 3 HDVs
    assert not np.allclose(out.states[0], out.states[1])  # sampled particles differ


def test_ts1_redraws_members_and_tsinf_keeps_one_per_particle():
    pred = EnsemblePredictor("ensemble", "cav", W, NETS["fcn"], members=5).eval()
    args = inputs("cav", b=3, horizon=12)
    pred.rollout_particles(**args, particles=16, propagation="tsinf", rng=np.random.default_rng(0))
    kept = pred.last_assignment  # (P, H)
    assert kept.shape == (16, 12) and (kept == kept[:, :1]).all()
    assert len(np.unique(kept[:, 0])) > 1  # different particles, different members
    pred.rollout_particles(**args, particles=16, propagation="ts1", rng=np.random.default_rng(0))
    redrawn = pred.last_assignment
    assert redrawn.shape == (16, 12) and (redrawn != redrawn[:, :1]).any(axis=1).all()


def test_each_particle_follows_its_member():
    pred = EnsemblePredictor("ensemble", "hdv", W, NETS["fcn"], members=4).eval()
    args = inputs("hdv", b=5, horizon=1)
    out = pred.rollout_particles(**args, particles=8, propagation="tsinf", rng=np.random.default_rng(2))
    with torch.no_grad():
        x = pred.normalised_inputs(torch.as_tensor(args["states"]), None)
        means, _ = pred.net.members_forward(x)
    next_by_member = args["states"][None, :, -1] + means.double().numpy() * pred.out_std.numpy() + pred.out_mean.numpy()
    np.testing.assert_allclose(out[:, :, 0], next_by_member[pred.last_assignment[:, 0]], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("probabilistic", [False, True])
def test_same_rng_same_futures(probabilistic):
    pred, _ = trained("linreg", "cav", probabilistic=probabilistic, epochs=2)
    args = inputs("cav", b=4, horizon=5)
    step = pred.stepper()
    for propagation in ("ts1", "tsinf"):
        a = pred.rollout_particles(**args, particles=5, propagation=propagation, rng=np.random.default_rng(7), step=step)
        b = pred.rollout_particles(**args, particles=5, propagation=propagation, rng=np.random.default_rng(7))
        c = pred.rollout_particles(**args, particles=5, propagation=propagation, rng=np.random.default_rng(8))
        np.testing.assert_array_equal(a, b)
        assert not np.array_equal(a, c)


def test_calibration_of_a_probabilistic_ensemble():
    pred, val = trained("fcn", "cav", probabilistic=True, epochs=10)
    cal = calibration(pred, val)
    assert 0.0 <= cal["coverage_1sigma"] <= cal["coverage_2sigma"] <= 1.0 and np.isfinite(cal["nll"])


def pair(probabilistic: bool, members: int = 2) -> dict:
    preds = {agent: EnsemblePredictor("ensemble-fcn", agent, W, NETS["fcn"], members=members, probabilistic=probabilistic).eval() for agent in ("cav", "hdv")}
    for pred in preds.values():
        torch.nn.init.normal_(pred.net.members[1].trunk.net[0].weight if probabilistic else pred.net.members[1].net[0].weight)
    return preds


@pytest.mark.parametrize("probabilistic", [False, True])
def test_an_ensemble_artifact_round_trips(tmp_path, probabilistic):
    preds = pair(probabilistic)
    folder = save_pair(preds, tmp_path / "ensemble-fcn")
    spec = {"members": 2, "probabilistic": probabilistic}
    assert json.loads((folder / "manifest.json").read_text())["ensemble"] == spec
    cav, hdv = load_pair(folder, window=W, kind="ensemble-fcn", ensemble=spec)
    assert isinstance(cav, EnsemblePredictor) and cav.spec == spec and hdv.spec == spec
    args = inputs("cav", b=3, horizon=4)
    for propagation in ("expectation", "ts1", "tsinf"):
        before = preds["cav"].rollout_particles(**args, particles=3, propagation=propagation, rng=np.random.default_rng(0))
        after = cav.rollout_particles(**args, particles=3, propagation=propagation, rng=np.random.default_rng(0))
        np.testing.assert_array_equal(before, after)


def test_a_mismatched_ensemble_artifact_is_refused_naming_the_file(tmp_path):
    folder = save_pair(pair(False), tmp_path / "ensemble-fcn")
    with pytest.raises(ArtifactError, match=r"cav\.pt: artifact ensemble is .*'members': 2.* but .*'members': 5"):
        load_pair(folder, window=W, ensemble={"members": 5, "probabilistic": False})
    with pytest.raises(ArtifactError, match=r"cav\.pt: artifact ensemble is .* but None"):
        load_pair(folder, window=W, ensemble=None)  # a plain predictor expected
    with pytest.raises(ArtifactError, match=r"manifest\.json: the pair's ensemble .*predictor\.members/probabilistic"):
        check_pair(folder, kind="ensemble-fcn", window=W, ensemble={"members": 2, "probabilistic": True})
    # a file whose weights are not its recorded members
    payload = torch.load(folder / "cav.pt", weights_only=True)
    bad = copy.deepcopy(payload)
    bad["ensemble"]["members"] = 3
    torch.save(bad, tmp_path / "cav.pt")
    from pipeline.predictors.artifact import load_predictor

    with pytest.raises(ArtifactError, match=r"cav\.pt: the ensemble record's members \(3\) is not the number of member networks its weights hold \(2\)"):
        load_predictor(tmp_path / "cav.pt", agent="cav", window=W)


@pytest.mark.parametrize("members", [10**7, 0, "2", True])
def test_an_ensemble_record_asking_for_other_members_than_it_stores_is_refused_before_it_is_built(tmp_path, members, monkeypatch):
    """A record of 1e7 members would build 1e7 networks before the weights were found not to
    fit; the count is checked against the stored weights first."""
    from pipeline.predictors import artifact

    folder = save_pair(pair(False), tmp_path / "ensemble-fcn")
    payload = torch.load(folder / "cav.pt", weights_only=True)
    payload["ensemble"]["members"] = members
    torch.save(payload, folder / "cav.pt")
    built = []
    monkeypatch.setattr(artifact, "EnsemblePredictor", lambda *a, **k: built.append(k) or pytest.fail("built"))
    with pytest.raises(ArtifactError, match=r"cav\.pt: the ensemble record's members .* is not the number of member networks its weights hold \(2\)"):
        artifact.load_predictor(folder / "cav.pt", agent="cav", window=W)
    assert built == []


def test_the_mlflow_model_loads_an_ensemble_pair(tmp_path):
    pytest.importorskip("mlflow")
    from pipeline.predictors.mlflow_model import PAIR_KEY, _python_model_class, example_input

    folder = save_pair(pair(True), tmp_path / "ensemble-fcn")
    model = _python_model_class()()
    model.load_context(type("Ctx", (), {"artifacts": {PAIR_KEY: str(folder)}})())
    out = model.predict(None, example_input(W))
    assert isinstance(model.cav, EnsemblePredictor) and out.shape == (2, 6) and np.isfinite(out.to_numpy()).all()


# --- config ------------------------------------------------------------------------------------


def test_the_ensemble_config_reads_its_base_option(tiny):
    app = validate(tiny("train_predictors", "predictor=ensemble", "predictor.base=fcn", "predictor.probabilistic=true"))
    p = app.predictor
    assert (p.kind, p.base, p.members, p.probabilistic) == ("ensemble-fcn", "fcn", 5, True)
    assert p.net == {"_target_": "pipeline.predictors.models.FCN", "hidden": 64} and (p.epochs, p.lr) == (150, 2.0e-3)
    assert validate(tiny("train_predictors", "predictor=ensemble", "predictor.epochs=3")).predictor.epochs == 3
    plain = validate(tiny("train_predictors"))
    assert (plain.predictor.base, plain.predictor.members, plain.predictor.probabilistic) == (None, 1, False)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["predictor=ensemble", "predictor.members=0"], r"^predictor\.members: must be >= 1"),
        (["predictor=ensemble", "predictor.members=65"], r"^predictor\.members: must be at most 64"),
        (["predictor=ensemble", "predictor.base=gru"], r"^predictor\.base: must be one of \['fcn', 'linreg', 'lstm'\]"),
        (["predictor=ensemble", "predictor.base=ensemble"], r"^predictor\.base: must be one of"),
        (["predictor=linreg", "predictor.members=3"], r"^predictor\.members: only an ensemble has it"),
        (["predictor=fcn", "predictor.probabilistic=true"], r"^predictor\.probabilistic: only an ensemble has it"),
    ],
)
def test_bad_ensemble_keys_are_named(tiny, overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate(tiny("train_predictors", *overrides))


def test_a_gaussian_head_needs_a_network_with_out_features(tiny, tmp_path):
    from tests.test_extending import extra_configs

    gru = "kind: gru\nnet:\n  _target_: tests.test_extending.TinyGRU\n  hidden: 8\nepochs: 1\n"
    search = extra_configs(tmp_path, {"predictor/gru.yaml": gru})
    app = tiny("train_predictors", search, "predictor=gru", "predictor.base=linreg", "predictor.members=2", "predictor.probabilistic=true")
    with pytest.raises(ConfigError, match=r"^predictor\.probabilistic: tests\.test_extending\.TinyGRU takes no `out_features`"):
        validate(app)


# --- the stages --------------------------------------------------------------------------------


def test_train_plan_retrain_with_an_ensemble(tiny, warmed):
    from stages import plan_eval, retrain, train_predictors

    ens = ["predictor=ensemble", "predictor.members=2"]
    m = train_predictors.run(tiny("train_predictors", *ens, "predictor.epochs=2", run="train"))
    for agent in ("cav", "hdv"):
        for key in ("val_coverage_1sigma", "val_coverage_2sigma", "val_nll"):
            assert np.isfinite(m[f"{agent}_{key}"])
    assert m["artifact"].endswith("ensemble-linreg")
    cav, _ = load_pair(m["artifact"], window=W, kind="ensemble-linreg")
    assert cav.spec == {"members": 2, "probabilistic": False}

    sampled = ["planner.dynamics.particles=4", "planner.dynamics.propagation=ts1"]
    out = plan_eval.run(tiny("plan_eval", *ens, *sampled, "episodes=1", "n=5", run="plan"))
    assert out["episodes"] == 1
    again = plan_eval.run(tiny("plan_eval", *ens, *sampled, "episodes=1", "n=5", run="plan2"))
    for key in ("successes", "decisions", "min_ttc_s", "crashes_at_fault"):  # the same seed, the same sampled futures
        assert again[key] == out[key], key
    with pytest.raises(ArtifactError, match=r"manifest\.json: the pair's ensemble"):
        plan_eval.run(tiny("plan_eval", "predictor=ensemble", "predictor.members=3", "episodes=1", run="bad"))

    r = retrain.run(tiny("retrain", *ens, "retrain.epochs=1", "retrain.eval_episodes=1", run="retrain"))
    assert np.isfinite(r["after_cav_val_coverage_2sigma"]) and np.isfinite(r["before_hdv_val_nll"])
