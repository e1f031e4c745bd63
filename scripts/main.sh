#!/usr/bin/env bash
# The main job: the whole pipeline on its defaults through DVC, then where to look.
set -euo pipefail
cd "$(dirname "$0")/.."
dvc repro "$@"
python -m pipeline.summary
