"""A trained model-free policy on disk: its weights and a manifest, published as one folder.

    <folder>/policy.pt      the policy network's state dict: tensors only (torch.save of a dict)
    <folder>/manifest.json  format, policy id, algorithm, network shape, view, what it was
                            trained on, and the SHA-256 of policy.pt

Nothing in the folder is code. stable-baselines3's own `save`/`load` pickles the whole model
(loading a zip from elsewhere can run anything); here only tensors are stored, read with
`torch.load(weights_only=True)` after their SHA-256 matched the manifest, and the network is
rebuilt by this project's code (`pipeline.peers.algorithms`) from the manifest's checked,
plain values. The folder is published with `pipeline.io.publish(directory=True)`: readers see
the previous policy or the new one, never a mix; a folder whose file does not match its
manifest, or whose manifest does not fit the weights, is refused naming the file.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from pipeline.errors import ConfigError
from pipeline.io import publish
from pipeline.peers.algorithms import algorithm_of, check_arch
from pipeline.peers.view import CLIP, VERSION, FixedView
from pipeline.predictors.artifact import MANIFEST, ArtifactError, folder_manifest
from pipeline.sim.actions import N_ACTIONS

FORMAT = "crash-avoidance-peer-policy/1"
WEIGHTS = "policy.pt"
MADE_BY = "train_peer"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def policy_id_of(state_dict: dict) -> str:
    """A content id of the weights: the same weights give the same id."""
    h = hashlib.sha256()
    for key, value in sorted(state_dict.items()):
        h.update(key.encode())
        h.update(value.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def _non_finite(state_dict: dict) -> list[str]:
    import torch

    return [k for k, v in state_dict.items() if v.is_floating_point() and not torch.isfinite(v).all()]


def save_policy(policy, folder: Path | str, *, algorithm: str, arch: dict, view: FixedView, trained: dict) -> Path:
    """Publish `policy` (a stable-baselines3 policy module) with its manifest; returns the folder.
    `trained`: what it was trained on (plain values: budget, reward, seed, scenario, run id)."""
    import torch

    state = {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()}
    bad = _non_finite(state)
    if bad:
        raise ArtifactError(f"{algorithm} policy: non-finite (NaN or inf) weights in {bad}; refusing to save it")
    manifest = {
        "format": FORMAT,
        "policy_id": policy_id_of(state),
        "algorithm": algorithm,
        "policy": check_arch(algorithm, arch),
        "view": view.spec(),
        "actions": N_ACTIONS,
        "trained": {k: v for k, v in trained.items() if isinstance(v, (str, int, float, bool))},
    }
    with publish(folder, directory=True) as out:
        torch.save(state, out.tmp / WEIGHTS)
        manifest["files"] = {WEIGHTS: _sha256(out.tmp / WEIGHTS)}
        (out.tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True, allow_nan=False))
    return out.path


def read_manifest(folder: Path | str) -> dict:
    """The checked manifest of a policy folder (before any weights are read)."""
    manifest = folder_manifest(folder, FORMAT, folder_kind="policy", published="policy", holds=WEIGHTS, made_by=MADE_BY)
    path = Path(folder) / MANIFEST
    try:
        algorithm_of(manifest.get("algorithm"), f"{path}: algorithm")
        check_arch(manifest["algorithm"], manifest.get("policy") or {}, f"{path}: policy")
        view = manifest.get("view") or {}
        if not isinstance(view, dict) or not isinstance(manifest.get("policy_id"), str):
            raise ConfigError(f"{path}: needs a `policy_id` string and a `view` object; retrain (stage `{MADE_BY}`)")
        if view.get("version") != VERSION:
            raise ConfigError(f"{path}: view {view.get('version')!r}, but this code builds {VERSION!r}; retrain (stage `{MADE_BY}`)")
        if FixedView(view.get("vehicles")).spec() != view:
            raise ConfigError(f"{path}: view {view} is not what FixedView builds")
    except ConfigError as e:
        raise ArtifactError(str(e)) from None
    if manifest.get("actions") != N_ACTIONS:
        raise ArtifactError(f"{path}: the policy has {manifest.get('actions')!r} actions, the env {N_ACTIONS}")
    if not isinstance(manifest.get("files"), dict) or not isinstance(manifest["files"].get(WEIGHTS), str):
        raise ArtifactError(f"{path}: no SHA-256 of {WEIGHTS}")
    return manifest


def load_policy(folder: Path | str):
    """(policy network in eval mode, view, manifest) of a published policy folder."""
    import gymnasium as gym
    import numpy as np
    import torch

    folder = Path(folder)
    manifest = read_manifest(folder)
    weights = folder / WEIGHTS
    if not weights.is_file():
        raise ArtifactError(f"{weights}: missing (the folder's manifest lists it)")
    if _sha256(weights) != manifest["files"][WEIGHTS]:
        raise ArtifactError(f"{weights} does not match {folder / MANIFEST} (SHA-256 differs: changed since publishing); retrain")
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - torch raises many types for corrupt or unsafe files
        raise ArtifactError(f"{weights}: not a readable tensor file: {str(e).splitlines()[0]}") from None
    if not isinstance(state, dict) or not all(isinstance(k, str) and torch.is_tensor(v) for k, v in state.items()):
        raise ArtifactError(f"{weights}: expected a dict of named tensors")
    bad = _non_finite(state)
    if bad:
        raise ArtifactError(f"{weights}: non-finite (NaN or inf) weights in {bad}")
    if policy_id_of(state) != manifest.get("policy_id"):
        raise ArtifactError(f"{weights}: its weights are not policy {manifest.get('policy_id')!r} of {folder / MANIFEST}")
    view = FixedView(manifest["view"]["vehicles"])
    policy_cls = algorithm_of(manifest["algorithm"]).policy_class()
    policy = policy_cls(
        gym.spaces.Box(-CLIP, CLIP, shape=(view.size,), dtype=np.float32),  # as in training
        gym.spaces.Discrete(N_ACTIONS),
        lambda _progress: 0.0,
        **manifest["policy"],
    )
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as e:
        raise ArtifactError(f"{weights}: weights do not fit the recorded network {manifest['policy']}: {str(e).splitlines()[0]}") from None
    policy.set_training_mode(False)
    return policy, view, manifest


def describe_policy(folder: Path | str) -> dict:
    """What a run logs of the policy it drives with (checked before any episode)."""
    manifest = read_manifest(folder)
    return {"folder": str(folder), "policy_id": manifest["policy_id"], "algorithm": manifest["algorithm"]}
