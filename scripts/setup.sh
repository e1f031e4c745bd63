#!/usr/bin/env bash
# Install everything this project needs into the current Python (idempotent, quick when done).
# torch comes first as the pinned CPU build: a bare `torch` requirement on a machine without
# torch would pull a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python}"
START=$SECONDS
step() { echo "setup [$((SECONDS - START)) s]: $*"; }
if ! "$PY" -c "import torch" >/dev/null 2>&1; then
    step "installing torch 2.13.0 (CPU build)"
    "$PY" -m pip install --quiet --progress-bar off "torch==2.13.0" || echo "setup: torch==2.13.0 unavailable here; the project's torch range will be used"
fi
step "installing the project and its extras (dev, ray, slurm, tune); a first install takes a few minutes"
# pip's own lines show the progress of a first install; a repeated one prints nothing
"$PY" -m pip install --progress-bar off --disable-pip-version-check -e ".[dev,ray,slurm,tune]" 2>&1 \
    | { grep -vE "^Requirement already satisfied|^Looking in (indexes|links)|^  Created wheel for crash-avoidance|^Successfully installed crash-avoidance-mbrl-[0-9.]*$|Running pip as the 'root' user|^Obtaining file|^  (Installing|Checking|Getting|Preparing|Building)|^(Building|Successfully built|Created wheel|  Stored in|Installing collected|  Attempting|    Found existing|    Uninstalling|      Successfully uninstalled)" || true; }
"$PY" -c "import torch, gymnasium, highway_env, hydra, mlflow, dvc" || { echo "setup: the install is incomplete (see pip's output above)"; exit 1; }
step "done"
