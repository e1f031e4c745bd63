"""A saved policy is weights plus a manifest, published whole, loaded without unpickling
anything, and refused (naming the file) when edited, mixed, unsafe or not what it claims."""

import json
import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch

import pipeline.io
from pipeline.peers.algorithms import ALGORITHMS
from pipeline.peers.artifact import MANIFEST, WEIGHTS, describe_policy, load_policy, read_manifest, save_policy
from pipeline.peers.view import CLIP, FixedView
from pipeline.predictors import ArtifactError

VIEW = FixedView(3)
ARCH = {"ppo": {"net_arch": [8]}, "dqn": {"net_arch": [8, 8]}, "qrdqn": {"net_arch": [8], "n_quantiles": 5}}


def fresh_policy(algorithm: str, seed: int = 0):
    torch.manual_seed(seed)
    space = gym.spaces.Box(-CLIP, CLIP, shape=(VIEW.size,), dtype=np.float32)
    return ALGORITHMS[algorithm].policy_class()(space, gym.spaces.Discrete(9), lambda _: 1e-3, **ARCH[algorithm])


def save(folder, algorithm="ppo", seed=0):
    return save_policy(fresh_policy(algorithm, seed), folder, algorithm=algorithm, arch=ARCH[algorithm], view=VIEW, trained={"env_steps": 10})


@pytest.mark.parametrize("algorithm", sorted(ALGORITHMS))
def test_a_loaded_policy_acts_exactly_as_the_saved_one(tmp_path, algorithm):
    policy = fresh_policy(algorithm)
    save_policy(policy, tmp_path / "p", algorithm=algorithm, arch=ARCH[algorithm], view=VIEW, trained={"env_steps": 10})
    loaded, view, manifest = load_policy(tmp_path / "p")
    x = np.random.default_rng(0).normal(size=(64, VIEW.size)).astype(np.float32)
    assert np.array_equal(policy.predict(x, deterministic=True)[0], loaded.predict(x, deterministic=True)[0])
    assert view == VIEW and manifest["algorithm"] == algorithm and manifest["trained"] == {"env_steps": 10}
    assert describe_policy(tmp_path / "p")["policy_id"] == manifest["policy_id"]


def test_an_edited_weights_file_is_refused_before_it_is_read(tmp_path):
    folder = save(tmp_path / "p")
    data = bytearray((folder / WEIGHTS).read_bytes())
    data[-20] ^= 0xFF
    (folder / WEIGHTS).write_bytes(bytes(data))
    with pytest.raises(ArtifactError, match="policy.pt does not match .*manifest.json.*SHA-256"):
        load_policy(folder)


def test_weights_from_another_policy_are_refused_even_with_a_matching_hash(tmp_path):
    a, b = save(tmp_path / "a", seed=0), save(tmp_path / "b", seed=1)
    (a / WEIGHTS).write_bytes((b / WEIGHTS).read_bytes())
    manifest = json.loads((a / MANIFEST).read_text())
    manifest["files"][WEIGHTS] = json.loads((b / MANIFEST).read_text())["files"][WEIGHTS]
    (a / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(ArtifactError, match="not policy"):
        load_policy(a)


class Payload:
    """Unpickling this writes a marker file: what a booby-trapped model file would do."""

    marker = None

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def test_a_file_that_would_run_code_when_unpickled_is_refused_and_runs_nothing(tmp_path):
    folder = save(tmp_path / "p")
    Payload.marker = tmp_path / "pwned"
    torch.save({"mlp_extractor.weight": Payload()}, folder / WEIGHTS)  # a pickle with a callable in it
    assert pickle.loads(pickle.dumps(Payload())) and Payload.marker.exists()  # the payload does run when unpickled
    Payload.marker.unlink()
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest["files"][WEIGHTS] = __import__("hashlib").sha256((folder / WEIGHTS).read_bytes()).hexdigest()
    (folder / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(ArtifactError, match="not a readable tensor file"):
        load_policy(folder)
    assert not Payload.marker.exists()


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda m: m.update(algorithm="a2c"), "algorithm: must be one of"),
        (lambda m: m["policy"].update(net_arch=["torch.nn.Linear"]), "net_arch: must be a list"),
        (lambda m: m["policy"].update(activation_fn="os.system"), "activation_fn: unknown key"),
        (lambda m: m["view"].update(version="fixed-view/0"), "retrain"),
        (lambda m: m["view"].update(size=7), "is not what FixedView builds"),
        (lambda m: m.update(actions=5), "5 actions"),
        (lambda m: m.update(format="something-else"), "not a crash-avoidance-peer-policy/1 manifest"),
        (lambda m: m.pop("policy_id"), "needs a `policy_id` string"),
        (lambda m: m.update(view="abc"), "a `view` object"),
    ],
)
def test_a_manifest_that_does_not_describe_a_policy_this_code_builds_is_refused_naming_it(tmp_path, edit, message):
    folder = save(tmp_path / "p")
    manifest = json.loads((folder / MANIFEST).read_text())
    edit(manifest)
    (folder / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(ArtifactError, match=message) as info:
        load_policy(folder)
    assert "manifest.json" in str(info.value)


def test_weights_that_do_not_fit_the_recorded_network_are_refused(tmp_path):
    folder = save(tmp_path / "p")
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest["policy"]["net_arch"] = [16]
    (folder / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(ArtifactError, match="do not fit the recorded network"):
        load_policy(folder)


def test_missing_folders_and_files_are_named(tmp_path):
    with pytest.raises(ArtifactError, match="no such policy folder.*train_peer"):
        read_manifest(tmp_path / "nothing")
    folder = save(tmp_path / "p")
    (folder / WEIGHTS).unlink()
    with pytest.raises(ArtifactError, match="policy.pt: missing"):
        load_policy(folder)


def test_non_finite_weights_are_never_published(tmp_path):
    policy = fresh_policy("ppo")
    with torch.no_grad():
        next(policy.parameters())[0, 0] = float("nan")
    with pytest.raises(ArtifactError, match="non-finite"):
        save_policy(policy, tmp_path / "p", algorithm="ppo", arch=ARCH["ppo"], view=VIEW, trained={})
    assert not (tmp_path / "p").exists()


def test_a_failed_publish_leaves_the_previous_policy_whole(tmp_path, monkeypatch):
    folder = save(tmp_path / "p", seed=0)
    before = read_manifest(folder)["policy_id"]

    def fail(tmp, target, *, exclusive):
        raise OSError("injected failure while publishing")

    monkeypatch.setattr(pipeline.io, "_commit", fail)
    with pytest.raises(OSError, match="injected"):
        save(tmp_path / "p", seed=1)
    monkeypatch.undo()
    assert load_policy(folder)[2]["policy_id"] == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
