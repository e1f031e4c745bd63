#!/usr/bin/env bash
# Install everything this project needs into the current Python (idempotent, quick when done).
# torch comes first as the pinned CPU build: a bare `torch` requirement on a machine without
# torch would pull a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python}"
if ! "$PY" -c "import torch" >/dev/null 2>&1; then
    "$PY" -m pip install --quiet "torch==2.13.0" || echo "setup: torch==2.13.0 unavailable here; the project's torch range will be used"
fi
"$PY" -m pip install --quiet -e ".[dev,ray,slurm,tune]"
