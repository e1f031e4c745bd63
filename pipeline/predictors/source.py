"""Where a stage takes its predictors from: the local artifact folder, or a tracking run.

`predictor.source` set to an MLflow run id (or `runs:/<run id>/model`) downloads that run's
`model/` artifacts (cav.pt, hdv.pt and manifest.json, as logged by train_predictors) through the
tracking server into `paths.output_dir/model-cache/<run id>/` (published whole, like any model
folder), so remote workers need no access to the trainer's disk. The downloaded files then go
through exactly the same checks as local ones.
"""

from __future__ import annotations

import re
from pathlib import Path

from pipeline.io import publish
from pipeline.predictors.artifact import ArtifactError

_RUN_ID = re.compile(r"^[0-9a-f]{32}$")


def parse_source(source: str) -> tuple[str, str]:
    """(run id, artifact path) of `runs:/<id>/<path>` or a bare 32-hex run id."""
    if _RUN_ID.match(source):
        return source, "model"
    m = re.match(r"^runs:/([0-9a-f]{32})/(.+)$", source)
    if not m:
        raise ArtifactError(f"predictor.source: expected an MLflow run id or runs:/<run id>/<path>, got {source!r}")
    return m.group(1), m.group(2).strip("/")


def models_folder(predictor_cfg, paths_cfg, tracking_cfg) -> Path:
    """The folder holding cav.pt and hdv.pt for this run (downloaded if from a tracking run)."""
    if not predictor_cfg.source:
        return Path(predictor_cfg.artifact)
    run_id, artifact_path = parse_source(predictor_cfg.source)
    from pipeline.tracking import Tracker

    client = Tracker.from_config(tracking_cfg).client()
    dest = Path(paths_cfg.output_dir) / "model-cache" / run_id / Path(artifact_path).name
    try:
        with publish(dest, directory=True) as out:
            local = Path(client.download_artifacts(run_id, artifact_path, dst_path=str(out.tmp)))
            for item in local.iterdir():  # the files themselves, not a nested copy of the folder
                item.rename(out.tmp / item.name)
            local.rmdir()
    except Exception as e:  # noqa: BLE001 - mlflow raises several types for a missing run/path
        raise ArtifactError(f"predictor.source={predictor_cfg.source}: cannot download {artifact_path!r} of run {run_id}: {e}") from None
    return dest
