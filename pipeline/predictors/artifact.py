"""Predictor artifacts: weights plus everything needed to rebuild and check them.

Each predictor is saved with `torch.save` as a dict of plain values and tensors, so loading
works with `torch.load(..., weights_only=True)`. Loading checks the artifact against what the
caller expects (agent, window, features) and refuses a mismatch with an `ArtifactError` naming
the file and the field.

The pair f_CAV / f_HDV is one unit: a folder holding `cav.pt`, `hdv.pt` and `manifest.json`
(the pair's id and each file's SHA-256), published in one step (`pipeline.io.publish`), so a
reader sees the old pair or the new pair, never a mix. `load_pair` refuses a folder whose files
do not match its manifest, naming both files. Weights or normalisation that are not finite are
never saved, and refused on load. An ensemble (`EnsemblePredictor`) is saved the same way, its
members' weights in one state dict, plus an `ensemble` record (members, probabilistic) in the
file and the manifest, checked against the config like the kind.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import re
import sys
from pathlib import Path

import torch

from pipeline.errors import ConfigError, UserError
from pipeline.io import publish
from pipeline.predictors.ensemble import EnsemblePredictor
from pipeline.predictors.predictor import Predictor
from pipeline.sim import CONTROL_FEATURES, STATE_FEATURES

FORMAT = "crash-avoidance-predictor/2"  # /2: the network as a `_target_` node (`net`)
PAIR_FORMAT = "crash-avoidance-predictor-pair/1"
AGENTS = ("cav", "hdv")
MANIFEST = "manifest.json"


class ArtifactError(UserError, RuntimeError):
    """A model artifact is missing, unreadable, or does not match its data or config."""


def _plain(value) -> bool:
    """A JSON scalar (no interpolation) or a list of them: what a network's arguments may be."""
    if isinstance(value, (list, tuple)):
        return all(_plain(v) for v in value)
    return value is None or isinstance(value, (bool, int, float)) or (isinstance(value, str) and "${" not in value)


def check_recorded_net(net, path: Path) -> None:
    """A network node read from an artifact is data, never code to run: its `_target_` must be a
    `torch.nn.Module` class of this project (`pipeline.*`) or of a module this process already
    imported (the configured network's), and its arguments plain values (no nested node, no
    Hydra directive such as `_args_`). Anything else is refused before it is instantiated."""
    if not isinstance(net, dict) or not isinstance(net.get("_target_"), str):
        raise ArtifactError(f"{path}: the recorded network is not a node with a `_target_`; retrain")
    target = net["_target_"]
    module_name, _, name = target.rpartition(".")
    if module_name == "pipeline" or module_name.startswith("pipeline."):
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            module = None
    else:
        module = sys.modules.get(module_name)
    cls = getattr(module, name, None) if module is not None else None
    if not (isinstance(cls, type) and issubclass(cls, torch.nn.Module)):
        raise ArtifactError(
            f"{path}: the recorded network {target!r} is not a network class of this project or of the configured "
            "predictor; refused (an artifact is data: it never names code to run)"
        )
    bad = sorted(k for k, v in net.items() if k != "_target_" and (k.startswith("_") or not _plain(v)))
    if bad:
        raise ArtifactError(f"{path}: the recorded network's arguments {bad} are not plain values; refused")


def _features(agent: str) -> list[str]:
    return list(STATE_FEATURES) + (list(CONTROL_FEATURES) if agent == "cav" else [])


def _non_finite(state_dict: dict) -> list[str]:
    return [k for k, v in state_dict.items() if torch.is_tensor(v) and v.is_floating_point() and not torch.isfinite(v).all()]


def ensemble_of(pred: Predictor) -> dict | None:
    """An ensemble's record (members, probabilistic); None for a plain predictor."""
    return pred.spec if isinstance(pred, EnsemblePredictor) else None


def ensemble_expected(predictor_cfg) -> dict | None:
    """The ensemble record a `predictor` config (`PredictorConfig`) asks for."""
    if predictor_cfg.base is None:
        return None
    return {"members": predictor_cfg.members, "probabilistic": predictor_cfg.probabilistic}


def _payload(pred: Predictor, meta: dict | None) -> dict:
    bad = _non_finite(pred.state_dict())
    if bad:
        raise ArtifactError(f"{pred.agent} predictor: non-finite (NaN or inf) values in {bad}; refusing to save it")
    ensemble = {"ensemble": ensemble_of(pred)} if ensemble_of(pred) else {}  # plain files as before
    return {
        **ensemble,
        "format": FORMAT,
        "kind": pred.kind,
        "agent": pred.agent,
        "window": pred.window,
        "net": pred.net_config,
        "features": _features(pred.agent),
        "target": list(STATE_FEATURES),
        "state_dict": {k: v.detach().clone() for k, v in pred.state_dict().items()},
        "meta": {k: v for k, v in (meta or {}).items() if isinstance(v, (str, int, float, bool))},
    }


def save_predictor(pred: Predictor, path: Path | str, meta: dict | None = None) -> Path:
    """One predictor to one file (atomically). Pipelines save pairs with `save_pair`."""
    payload = _payload(pred, meta)
    with publish(path) as out:
        torch.save(payload, out.tmp)
    return out.path


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def pair_id_of(preds: dict[str, Predictor]) -> str:
    """A content id of the pair: the same weights give the same id (and the same file hashes,
    so DVC sees an unchanged output), different weights a different one."""
    h = hashlib.sha256()
    for agent in AGENTS:
        for key, value in sorted(preds[agent].state_dict().items()):
            h.update(f"{agent}.{key}".encode())
            h.update(value.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def save_pair(preds: dict[str, Predictor], folder: Path | str, meta: dict | None = None, *, exclusive: bool = False) -> Path:
    """Publish f_CAV and f_HDV with their manifest as one folder; returns the folder.
    `exclusive`: never replace an existing folder, take `folder-2`, `folder-3`... instead."""
    pair_id = pair_id_of(preds)
    payloads = {agent: _payload(preds[agent], {**(meta or {}), "agent": agent, "pair_id": pair_id}) for agent in AGENTS}
    with publish(folder, directory=True, exclusive=exclusive) as out:
        files = {}
        for agent, payload in payloads.items():
            torch.save(payload, out.tmp / f"{agent}.pt")
            files[f"{agent}.pt"] = _sha256(out.tmp / f"{agent}.pt")
        manifest = {"format": PAIR_FORMAT, "pair_id": pair_id, "kind": preds["cav"].kind, "window": preds["cav"].window, "files": files}
        if ensemble_of(preds["cav"]):
            manifest["ensemble"] = ensemble_of(preds["cav"])
        (out.tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True))
    return out.path


def load_predictor(
    path: Path | str,
    *,
    agent: str,
    window: int | None = None,
    kind: str | None = None,
    ensemble: dict | None | bool = False,
    made_by: str = "train_predictors",
) -> Predictor:
    """Rebuild a predictor; refuse it if it is not the expected agent/window/kind/features, or
    (`ensemble` given: a record, or None for a plain predictor) not the expected ensemble."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"{path}: no such model artifact (it is written by the `{made_by}` stage)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - torch raises many types for corrupt files
        raise ArtifactError(f"{path}: not a readable model artifact (truncated or corrupt?): {e}") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ArtifactError(f"{path}: not a {FORMAT} artifact (an older format? retrain with `{made_by}`)")
    expected = {"agent": agent, "features": _features(agent), "target": list(STATE_FEATURES)}
    if window is not None:
        expected["window"] = window
    if kind is not None:
        expected["kind"] = kind
    if ensemble is not False:
        expected["ensemble"] = ensemble
    for key, value in expected.items():
        if payload.get(key) != value:
            raise ArtifactError(
                f"{path}: artifact {key} is {payload.get(key)!r} but {value!r} is expected here; "
                f"retrain with the current config (stage `{made_by}`)"
            )
    bad = _non_finite(payload.get("state_dict", {}))
    if bad:
        raise ArtifactError(f"{path}: non-finite (NaN or inf) values in {bad}; retrain (stage `{made_by}`)")
    check_recorded_net(payload.get("net"), path)
    check_recorded_sizes(payload.get("net"), payload.get("state_dict", {}), path)
    record = payload.get("ensemble")
    if record and not (isinstance(record, dict) and all(isinstance(k, str) and not k.startswith("_") and _plain(v) for k, v in record.items())):
        raise ArtifactError(f"{path}: the ensemble record is not plain values; refused")
    if record:
        check_recorded_members(record, payload.get("state_dict", {}), path)
    try:
        args = (payload["kind"], payload["agent"], payload["window"], payload["net"])
        pred = EnsemblePredictor(*args, **payload["ensemble"]) if payload.get("ensemble") else Predictor(*args)
    except (KeyError, TypeError, ValueError, ConfigError) as e:
        raise ArtifactError(f"{path}: the recorded network cannot be rebuilt ({e}); retrain (stage `{made_by}`)") from None
    try:
        pred.load_state_dict(payload["state_dict"])
    except RuntimeError as e:
        raise ArtifactError(f"{path}: weights do not fit the recorded architecture: {e}") from None
    pred.eval()
    pred.meta = payload.get("meta", {})
    return pred


def stored_members(state_dict: dict, prefix: str) -> int:
    """How many networks a state dict holds in the module list at `prefix` (its `<prefix>.<i>.`
    keys): what an ensemble's recorded member count is checked against before it is built."""
    pattern = re.compile(rf"^{re.escape(prefix)}\.(\d+)\.")
    return len({int(m.group(1)) for key in (state_dict or {}) if (m := pattern.match(str(key)))})


def check_recorded_members(record: dict, state_dict: dict, path: Path) -> None:
    """Before the ensemble is built: its record's `members` is the number of member networks
    whose weights the file holds, so a file cannot ask for more networks than it stores."""
    stored = stored_members(state_dict, "net.members")
    members = record.get("members")
    if not (isinstance(members, int) and not isinstance(members, bool) and members == stored):
        raise ArtifactError(f"{path}: the ensemble record's members ({members!r}) is not the number of member "
                            f"networks its weights hold ({stored}); refused")  # fmt: skip


def check_recorded_sizes(net: dict, state_dict: dict, path: Path) -> None:
    """Before the network is built: no integer argument of the recorded network (a layer's width,
    a count) exceeds the largest dimension of the weights stored beside it, so a file cannot ask
    for a network far larger than the one it holds."""
    dims = [d for v in (state_dict or {}).values() if torch.is_tensor(v) for d in v.shape]
    largest = max(dims, default=0)
    big = sorted(k for k, v in net.items() if isinstance(v, int) and not isinstance(v, bool) and v > largest)
    if big:
        raise ArtifactError(f"{path}: the recorded network's {big} exceed every dimension of its weights ({largest}); "
                            "the file does not hold that network; refused")  # fmt: skip


def folder_manifest(folder: Path | str, fmt: str, *, folder_kind: str, published: str, holds: str, made_by: str) -> dict:
    """The manifest (MANIFEST, of format `fmt`) of a published folder; refuses a folder that
    is missing, not a folder, or has none. `folder_kind` ("model"), `published` ("model pair")
    and `holds` (its files) name it in the errors, `made_by` the stage that writes it."""
    folder = Path(folder)
    if not folder.exists():
        raise ArtifactError(f"{folder}: no such {folder_kind} folder (it is written by the `{made_by}` stage)")
    if not folder.is_dir():
        raise ArtifactError(f"{folder}: is a file, expected a {folder_kind} folder holding {holds} and {MANIFEST}")
    path = folder / MANIFEST
    if not path.is_file():
        raise ArtifactError(f"{path}: missing; {folder} is not a published {published} (rerun the `{made_by}` stage)")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ArtifactError(f"{path}: not a readable manifest: {e}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != fmt:
        raise ArtifactError(f"{path}: not a {fmt} manifest")
    return manifest


def read_manifest(folder: Path | str, made_by: str = "train_predictors") -> dict:
    """The pair's manifest; refuses a folder that is missing, not a folder, or has none, and a
    manifest without a `pair_id` string or a `files` object of name -> SHA-256 strings."""
    manifest = folder_manifest(folder, PAIR_FORMAT, folder_kind="model", published="model pair", holds="cav.pt, hdv.pt", made_by=made_by)
    files = manifest.get("files")
    if not isinstance(manifest.get("pair_id"), str) or not (isinstance(files, dict) and all(isinstance(v, str) for v in files.values())):
        raise ArtifactError(f"{Path(folder) / MANIFEST}: needs a `pair_id` string and `files` (name -> SHA-256 strings); "
                            f"not a published pair (rerun the `{made_by}` stage)")  # fmt: skip
    return manifest


def manifest_window(folder: Path | str, made_by: str = "train_predictors") -> int:
    """The history window the pair in `folder` was trained with, from its manifest; refused by
    name unless it is a positive integer."""
    window = read_manifest(folder, made_by).get("window")
    if not isinstance(window, int) or isinstance(window, bool) or window < 1:
        raise ArtifactError(f"{Path(folder) / MANIFEST}: the pair's window is {window!r}, not a positive integer; "
                            f"not a published pair (rerun the `{made_by}` stage)")  # fmt: skip
    return window


def check_pair(folder: Path | str, *, kind: str, window: int, ensemble: dict | None = None, made_by: str = "train_predictors") -> dict:
    """Before any work: the folder is a published pair of the configured kind and window (and
    ensemble record: members, probabilistic; None for a plain pair)."""
    manifest = read_manifest(folder, made_by)
    checks = (("kind", kind, "predictor.kind"), ("window", window, "window"), ("ensemble", ensemble, "predictor.members/probabilistic"))
    for key, expected, config_key in checks:
        if manifest.get(key) != expected:
            raise ArtifactError(
                f"{Path(folder) / MANIFEST}: the pair's {key} is {manifest.get(key)!r} but {config_key}={expected!r}; "
                f"use a matching {config_key}, or train a pair for it (stage `{made_by}`)"
            )
    return manifest


def load_pair(folder: Path | str, *, window: int, kind: str | None = None, ensemble: dict | None | bool = False) -> tuple[Predictor, Predictor]:
    """(f_CAV, f_HDV) from a published pair folder; refuses files that are not its pair (or,
    `ensemble` given, not that ensemble: see `load_predictor`)."""
    folder = Path(folder)
    manifest = read_manifest(folder)
    files = [folder / f"{agent}.pt" for agent in AGENTS]
    changed = [p.name for p in files if p.is_file() and _sha256(p) != manifest["files"].get(p.name)]
    preds = tuple(load_predictor(p, agent=agent, window=window, kind=kind, ensemble=ensemble) for p, agent in zip(files, AGENTS))
    ids = [pred.meta.get("pair_id") for pred in preds]
    if changed or ids[0] != ids[1] or ids[0] != manifest.get("pair_id"):
        raise ArtifactError(
            f"{files[0]} and {files[1]} are not one published pair (pair ids {ids[0]!r} and {ids[1]!r}, "
            f"manifest {manifest.get('pair_id')!r}; changed since publishing: {changed or 'none'}); "
            "retrain, or restore both files together"
        )
    return preds
