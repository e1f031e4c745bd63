"""A model artifact is data: whatever its recorded network node says, loading it never runs
code it names (a pickle through torch.load, open(), another loader), and a tracking source
never reaches outside its run's artifacts."""

import pickle

import pytest
import torch

from pipeline.predictors.artifact import ArtifactError, load_pair, save_pair
from pipeline.predictors.source import parse_source
from tests.conftest import make_predictor


def booby_trapped_pickle(tmp_path):
    sentinel = tmp_path / "code-ran"
    payload = tmp_path / "payload.pkl"
    # a pickle whose loading creates `sentinel` (exec of a one-line program)
    code = f"open({str(sentinel)!r}, 'w').write('x')"
    payload.write_bytes(pickle.dumps(_Exec(code)))
    return payload, sentinel


class _Exec:
    def __init__(self, code):
        self.code = code

    def __reduce__(self):
        return (exec, (self.code,))


def pair_with_net(tmp_path, net_of):
    """A published linreg pair whose cav.pt's recorded network node is `net_of(node)`."""
    folder = save_pair({a: make_predictor("linreg", a, 5) for a in ("cav", "hdv")}, tmp_path / "pair")
    path = folder / "cav.pt"
    payload = torch.load(path, weights_only=True)
    payload["net"] = net_of(payload["net"])
    torch.save(payload, path)
    return folder


@pytest.mark.parametrize(
    "net_of",
    [
        lambda node, f=None: {"_target_": "torch.load", "f": str(f), "weights_only": False},
        lambda node, f=None: {"_target_": "builtins.open", "file": str(f), "mode": "r"},
        lambda node, f=None: {"_target_": "mlflow.pyfunc.load_model", "model_uri": str(f)},
        lambda node, f=None: {**node, "hidden": {"_target_": "torch.load", "f": str(f), "weights_only": False}},
        lambda node, f=None: {**node, "_args_": [str(f)]},
        lambda node, f=None: {**node, "bias": "${oc.env:HOME}"},
    ],
    ids=["torch.load", "open", "another-loader", "nested-node", "hydra-directive", "interpolation"],
)
def test_a_recorded_network_that_names_code_is_refused_before_it_runs(tmp_path, net_of):
    payload, sentinel = booby_trapped_pickle(tmp_path)
    folder = pair_with_net(tmp_path, lambda node: net_of(node, payload))
    with pytest.raises(ArtifactError, match=r"cav\.pt: the recorded network"):
        load_pair(folder, window=5, kind="linreg")
    assert not sentinel.exists()


def test_the_unmodified_pair_still_loads(tmp_path):
    folder = pair_with_net(tmp_path, lambda node: node)
    f_cav, f_hdv = load_pair(folder, window=5, kind="linreg")
    assert f_cav.net_config["_target_"].startswith("pipeline.predictors.") and f_hdv.agent == "hdv"


@pytest.mark.parametrize("path", ["../../..", "model/../..", "./model", "model//x"])
def test_a_run_source_stays_inside_the_run_artifacts(path):
    with pytest.raises(ArtifactError, match="inside the run's artifacts"):
        parse_source(f"runs:/{'a' * 32}/{path}")
    assert parse_source(f"runs:/{'a' * 32}/model") == ("a" * 32, "model")


@pytest.mark.parametrize("kind", ["fcn", "lstm"])
def test_a_recorded_network_larger_than_its_weights_is_refused_before_it_is_built(tmp_path, kind):
    """A file asking for a layer of 1e9 units would allocate gigabytes before the weights are
    found not to fit; the sizes are checked against the stored weights first."""
    folder = save_pair({a: make_predictor(kind, a, 5, hidden=8) for a in ("cav", "hdv")}, tmp_path / "pair")
    path = folder / "cav.pt"
    payload = torch.load(path, weights_only=True)
    payload["net"] = {**payload["net"], "hidden": 10**9}
    torch.save(payload, path)
    with pytest.raises(ArtifactError, match=r"cav\.pt: the recorded network's \['hidden'\] exceed every dimension"):
        load_pair(folder, window=5, kind=kind)


@pytest.mark.parametrize(
    "edit", [lambda m: m.pop("pair_id"), lambda m: m.update(files=["cav.pt"]), lambda m: m.update(pair_id=7)],
    ids=["no-pair-id", "files-a-list", "pair-id-a-number"],
)
def test_a_pair_manifest_missing_its_fields_is_refused_naming_it(tmp_path, edit):
    import json

    from pipeline.predictors.artifact import MANIFEST, read_manifest

    folder = save_pair({a: make_predictor("linreg", a, 5) for a in ("cav", "hdv")}, tmp_path / "pair")
    manifest = json.loads((folder / MANIFEST).read_text())
    edit(manifest)
    (folder / MANIFEST).write_text(json.dumps(manifest))
    for read in (lambda: read_manifest(folder), lambda: load_pair(folder, window=5, kind="linreg")):
        with pytest.raises(ArtifactError, match=r"manifest\.json: needs a `pair_id` string and `files`"):
            read()
