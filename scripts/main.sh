#!/usr/bin/env bash
# The main job: the whole pipeline on its defaults through DVC, then where to look.
set -euo pipefail
cd "$(dirname "$0")/.."
echo "main job: warm-up, training, evaluation, retraining, the paper preset and the references, then one table (stages already up to date are skipped)"
started=$(mktemp)
trap 'rm -f "$started"' EXIT
if ! dvc repro --quiet "$@"; then  # quiet: each stage prints its own lines, DVC's advice is left out
    echo "main job: a stage failed (its error is above); \`dvc repro\` shows DVC's own account" >&2
    exit 1
fi
if [ ! outputs/dvc/summary.md -nt "$started" ]; then  # everything was up to date: the table was not printed
    python -m pipeline.summary
fi
