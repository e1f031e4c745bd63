"""The value network and its artifact: trained to the targets, published as one folder, refused
on load if its file or layout does not match, naming the file and the key."""

import json

import numpy as np
import pytest
import torch

from pipeline.predictors.artifact import ArtifactError
from pipeline.value.features import feature_names
from pipeline.value.model import MANIFEST, WEIGHTS, ValueModel, check_value, load_value, save_value, train_value
from pipeline.value.targets import Targets


def toy_targets(n=600, seed=0, vehicles=2):
    """A crash is likelier the nearer the low road edge; the step cost grows with speed (rows
    without transitions: each its own one-step episode)."""
    rng = np.random.default_rng(seed)
    f = rng.normal(size=(n, len(feature_names(vehicles))))
    crash = (rng.uniform(size=n) < 1 / (1 + np.exp(3 * f[:, 0]))).astype(float)
    step = np.exp(1.5 + f[:, 2])
    return Targets(f, step, crash, np.arange(n) // 10, np.full(n, 4), step, np.full(n, -1), crash)


CHAIN = 5  # states of the toy chain
GOOD = 4  # the one action that moves on along it; any other crashes


def chain_targets(episodes=1500, seed=0, gamma=0.9, vehicles=2):
    """A chain of CHAIN states: the action GOOD moves to the next state (the last one ends the
    episode safely), any other action crashes; each step costs 0.1. Driven by a behaviour that
    takes GOOD half the time, so most episodes crash: its remaining cost is far above the best."""
    rng = np.random.default_rng(seed)
    width = len(feature_names(vehicles))
    rows = {f: [] for f in Targets.FIELDS}
    for ep in range(episodes):
        first = len(rows["episode"])
        for state in range(CHAIN):
            action = GOOD if rng.uniform() < 0.5 else int(rng.choice([a for a in range(9) if a != GOOD]))
            features = np.zeros(width)
            features[0] = state
            features[1:] = 0.01 * rng.normal(size=width - 1)
            ends = action != GOOD or state == CHAIN - 1
            rows["features"].append(features)
            rows["episode"].append(ep)
            rows["action"].append(action)
            rows["next_cost"].append(0.1)
            rows["next_row"].append(-1 if ends else len(rows["episode"]))
            rows["next_crash"].append(float(action != GOOD))
            if ends:
                break
        step, crash = 0.0, 0.0  # the realised (Monte Carlo) parts, back from the episode's end
        for t in range(len(rows["episode"]) - 1, first - 1, -1):
            later = rows["next_row"][t] >= 0
            step = rows["next_cost"][t] + (gamma * step if later else 0.0)
            crash = rows["next_crash"][t] + (gamma * crash if later else 0.0)
            rows["step_cost"].insert(first, step)
            rows["crash"].insert(first, crash)
    return Targets(**{f: np.asarray(v) for f, v in rows.items()})


def test_fitted_q_learns_the_cheapest_action_where_the_data_mostly_crashed():
    """Fitted Q values each state by its best action, which the recorded behaviour took only
    half the time: at the chain's start it predicts no crash (the realised remaining cost there
    is mostly a crash, and the Monte Carlo value says so), and its cheapest action is GOOD."""
    from pipeline.value.model import train_fitted_q

    targets = chain_targets()
    starts = targets.features[:CHAIN].copy()
    starts[:, 0] = np.arange(CHAIN)
    starts[:, 1:] = 0.0
    torch.manual_seed(0)
    q = ValueModel(vehicles=2, hidden=32, members=2, crash_cost=100.0, discount=0.9, actions=9)
    train_fitted_q(q, targets, iterations=10, epochs=110, batch_size=128, lr=3e-3, weight_decay=0.0,
                   generator=torch.Generator().manual_seed(0))  # fmt: skip
    mc = ValueModel(vehicles=2, hidden=32, members=2, crash_cost=100.0, discount=0.9)
    train_value(mc, targets, epochs=110, batch_size=128, lr=3e-3, weight_decay=0.0, generator=torch.Generator().manual_seed(0))
    best = np.array([0.1 * sum(0.9**k for k in range(CHAIN - state)) for state in range(CHAIN)])  # GOOD to the end
    v_q, _ = q.predict(starts)
    v_mc, _ = mc.predict(starts)
    realised = targets.remaining(100.0)[targets.features[:, 0] == 0].mean()
    assert realised > 50 and v_mc[0] > 50  # the behaviour mostly crashes from the start, and the Monte Carlo value learns that
    np.testing.assert_allclose(v_q, best, atol=0.05)  # Q: the best action's cost from each state, no crash
    with torch.no_grad():
        cheapest = q.costs(q.heads(torch.as_tensor(starts, dtype=torch.float32))).mean(0).argmin(-1)
    assert cheapest.tolist() == [GOOD] * CHAIN


def test_the_transitions_add_up_to_the_realised_cost_and_survive_an_episode_split():
    """step_cost[t] = next_cost[t] + gamma x step_cost[next_row[t]] (nothing after the end),
    crash likewise, on the whole rows and on an episode-wise subset (next_row renumbered)."""
    targets = chain_targets(episodes=50, seed=3)
    for part in (targets, targets.subset(targets.episode % 2 == 1)):
        later = part.next_row >= 0
        follow = np.where(later, part.next_row, 0)
        np.testing.assert_allclose(part.step_cost, part.next_cost + np.where(later, 0.9 * part.step_cost[follow], 0.0))
        np.testing.assert_allclose(part.crash, part.next_crash + np.where(later, 0.9 * part.crash[follow], 0.0))
        assert (part.episode[follow][later] == part.episode[later]).all()
    with pytest.raises(ValueError, match="keep whole episodes"):
        targets.subset(np.arange(len(targets.episode)) % 2 == 0)


def test_a_q_value_is_published_and_loads_to_the_same_predictions(tmp_path):
    from pipeline.value.model import train_fitted_q

    q = ValueModel(vehicles=2, hidden=8, members=2, crash_cost=100.0, discount=0.9, actions=9)
    train_fitted_q(q, chain_targets(episodes=30), iterations=2, epochs=3, batch_size=64, lr=1e-3, weight_decay=0.0,
                   generator=torch.Generator().manual_seed(0))  # fmt: skip
    folder = save_value(q, tmp_path / "q")
    loaded = load_value(folder)
    x = chain_targets(episodes=5, seed=1).features
    assert loaded.actions == 9
    np.testing.assert_array_equal(loaded.predict(x)[0], q.predict(x)[0])


def trained(members=2, epochs=40):
    torch.manual_seed(0)
    model = ValueModel(vehicles=2, hidden=16, members=members, crash_cost=100.0, discount=0.9)
    losses = train_value(model, toy_targets(), epochs=epochs, batch_size=64, lr=3e-3, weight_decay=0.0, generator=torch.Generator().manual_seed(0))
    return model, losses


def test_training_lowers_the_loss_and_the_value_ranks_held_out_states_by_their_cost():
    model, losses = trained()
    assert losses[-1] < 0.7 * losses[0]
    held_out = toy_targets(seed=1)
    value, spread = model.predict(held_out.features)
    assert value.shape == spread.shape == (600,) and np.all(spread >= 0)
    expected = held_out.step_cost + 100.0 / (1 + np.exp(3 * held_out.features[:, 0]))
    assert np.corrcoef(np.argsort(np.argsort(value)), np.argsort(np.argsort(expected)))[0, 1] > 0.9


def test_a_published_value_loads_to_the_same_predictions(tmp_path):
    model, _ = trained(epochs=2)
    folder = save_value(model, tmp_path / "value")
    assert sorted(p.name for p in folder.iterdir()) == [MANIFEST, WEIGHTS]
    x = toy_targets(n=20).features
    np.testing.assert_array_equal(load_value(folder).predict(x)[0], model.predict(x)[0])


def test_an_edited_weights_file_is_refused_naming_it(tmp_path):
    model, _ = trained(epochs=1)
    folder = save_value(model, tmp_path / "value")
    other = ValueModel(vehicles=2, hidden=16, members=2, crash_cost=100.0, discount=0.9)
    (folder / WEIGHTS).write_bytes((save_value(other, tmp_path / "other") / WEIGHTS).read_bytes())
    with pytest.raises(ArtifactError, match=rf"{WEIGHTS}: does not match .*{MANIFEST}"):
        load_value(folder)


@pytest.mark.parametrize("key, value, named", [("features", ["x", "y"], "features"), ("state_features", ["x", "y", "vx", "vy"], "state_features"),
                                               ("vehicles", 3, "features")])  # 3 slots: not the 2 slots' features it records
def test_a_value_of_another_data_layout_is_refused_naming_the_manifest_and_the_key(tmp_path, key, value, named):
    model, _ = trained(epochs=1)
    folder = save_value(model, tmp_path / "value")
    manifest = json.loads((folder / MANIFEST).read_text())
    (folder / MANIFEST).write_text(json.dumps({**manifest, key: value}))
    with pytest.raises(ArtifactError, match=rf"{MANIFEST}: the value's {named} is"):
        check_value(folder)


@pytest.mark.parametrize("key, value", [("members", 10**6), ("hidden", 10**6), ("members", 1), ("hidden", True), ("actions", 10**6)])
def test_a_value_asking_for_another_network_than_it_stores_is_refused_before_it_is_built(tmp_path, key, value, monkeypatch):
    """The weights file and its manifest both edited to record a far larger network (the
    checksum updated to match): the sizes are checked against the stored weights before any
    network is built."""
    import hashlib

    from pipeline.value import model as value_model

    model, _ = trained(epochs=1)
    folder = save_value(model, tmp_path / "value")
    payload = torch.load(folder / WEIGHTS, weights_only=True)
    torch.save({**payload, key: value}, folder / WEIGHTS)
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest[key] = value
    manifest["files"][WEIGHTS] = hashlib.sha256((folder / WEIGHTS).read_bytes()).hexdigest()
    (folder / MANIFEST).write_text(json.dumps(manifest))
    monkeypatch.setattr(value_model, "ValueModel", lambda *a, **k: pytest.fail("a network was built"))
    with pytest.raises(ArtifactError, match=rf"{WEIGHTS}: the recorded {key} \({value!r}\) is not that of the weights it stores"):
        load_value(folder)


def test_a_folder_that_is_not_a_value_is_refused_before_any_work(tmp_path):
    with pytest.raises(ArtifactError, match="no such value folder.*train_value"):
        check_value(tmp_path / "missing")
    (tmp_path / "pair").mkdir()
    (tmp_path / "pair" / MANIFEST).write_text(json.dumps({"format": "crash-avoidance-predictor-pair/1"}))
    with pytest.raises(ArtifactError, match="not a crash-avoidance-value/1 manifest"):
        check_value(tmp_path / "pair")


def test_non_finite_weights_are_never_published(tmp_path):
    model, _ = trained(epochs=1)
    with torch.no_grad():
        model.nets[0][0].weight[0, 0] = float("nan")
    with pytest.raises(ArtifactError, match="non-finite"):
        save_value(model, tmp_path / "value")
    assert not (tmp_path / "value").exists()


def test_the_numpy_prediction_is_the_networks_and_follows_further_training():
    model, _ = trained(epochs=2)
    x = toy_targets(n=30, seed=2).features
    with torch.no_grad():
        heads = model.heads(torch.as_tensor(x, dtype=torch.float32)).double()
    step = torch.expm1(heads[..., 0].mean(0) * float(model.cost_std) + float(model.cost_mean)).clamp_min(0.0)
    expected = step + model.crash_cost * torch.sigmoid(heads[..., 1]).mean(0)
    np.testing.assert_allclose(model.predict(x)[0], expected.numpy(), rtol=1e-5)
    before = model.predict(x)[0]
    train_value(model, toy_targets(seed=3), epochs=2, batch_size=64, lr=3e-3, weight_decay=0.0, generator=torch.Generator().manual_seed(1))
    assert not np.allclose(model.predict(x)[0], before)  # not a stale copy of the old weights
