"""Predictor artifacts: weights plus everything needed to rebuild and check them.

Saved with `torch.save` (atomically: temporary file, then rename) as a dict of plain
values and tensors, so loading works with `torch.load(..., weights_only=True)`. Loading
checks the artifact against what the caller expects (agent, window, features) and refuses
a mismatch with an `ArtifactError` naming the file and the field.
"""

from __future__ import annotations

from pathlib import Path

import torch

from pipeline.io import atomic_path
from pipeline.predictors.predictor import Predictor
from pipeline.sim import CONTROL_FEATURES, STATE_FEATURES

FORMAT = "crash-avoidance-predictor/1"


class ArtifactError(RuntimeError):
    """A model artifact is missing, unreadable, or does not match its data or config."""


def _features(agent: str) -> list[str]:
    return list(STATE_FEATURES) + (list(CONTROL_FEATURES) if agent == "cav" else [])


def save_predictor(pred: Predictor, path: Path | str, meta: dict | None = None) -> Path:
    path = Path(path)
    payload = {
        "format": FORMAT,
        "kind": pred.kind,
        "agent": pred.agent,
        "window": pred.window,
        "hidden": pred.hidden,
        "features": _features(pred.agent),
        "target": list(STATE_FEATURES),
        "state_dict": {k: v.detach().clone() for k, v in pred.state_dict().items()},
        "meta": {k: v for k, v in (meta or {}).items() if isinstance(v, (str, int, float, bool))},
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
    return path


def load_predictor(
    path: Path | str,
    *,
    agent: str,
    window: int | None = None,
    kind: str | None = None,
    made_by: str = "train_predictors",
) -> Predictor:
    """Rebuild a predictor; refuse it if it is not the expected agent/window/kind/features."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"{path}: no such model artifact (it is written by the `{made_by}` stage)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - torch raises many types for corrupt files
        raise ArtifactError(f"{path}: not a readable model artifact (truncated or corrupt?): {e}") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ArtifactError(f"{path}: not a {FORMAT} artifact")
    expected = {"agent": agent, "features": _features(agent), "target": list(STATE_FEATURES)}
    if window is not None:
        expected["window"] = window
    if kind is not None:
        expected["kind"] = kind
    for key, value in expected.items():
        if payload.get(key) != value:
            raise ArtifactError(
                f"{path}: artifact {key} is {payload.get(key)!r} but {value!r} is expected here; "
                f"retrain with the current config (stage `{made_by}`)"
            )
    pred = Predictor(payload["kind"], payload["agent"], payload["window"], payload["hidden"])
    try:
        pred.load_state_dict(payload["state_dict"])
    except RuntimeError as e:
        raise ArtifactError(f"{path}: weights do not fit the recorded architecture: {e}") from None
    pred.eval()
    pred.meta = payload.get("meta", {})
    return pred


def load_pair(folder: Path | str, *, window: int, kind: str | None = None) -> tuple[Predictor, Predictor]:
    """(f_CAV, f_HDV) from a folder holding cav.pt and hdv.pt."""
    folder = Path(folder)
    return (
        load_predictor(folder / "cav.pt", agent="cav", window=window, kind=kind),
        load_predictor(folder / "hdv.pt", agent="hdv", window=window, kind=kind),
    )
