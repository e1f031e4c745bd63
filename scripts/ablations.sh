#!/usr/bin/env bash
# What each part of the default planner is worth: the default (escape with the main job's
# retrained pair) and the same planner with one part removed or changed, each a named experiment
# (conf/experiment/), on the same 300 episodes: 100 a speed at 15, 20 and 25 m/s, seed=3, seeds
# no other page evaluates. Every row is paired with the default (McNemar) and the table is
# published as docs/results/ablations.md. Run `bash scripts/main.sh` first (it trains the pair).
set -euo pipefail
cd "$(dirname "$0")/.."
pair=outputs/models/fcn-retrained
[ -f "$pair/manifest.json" ] || { echo "ablations.sh: $pair is missing: run bash scripts/main.sh first" >&2; exit 1; }
EXTRA="predictor.artifact=$pair" SEED=3 EPISODES=100 PAGE=ablations \
    bash benchmarks/planners.sh default no_envelope no_crash_check no_tail no_hold_sequences no_cem \
    one_circle short_horizon long_horizon_cem2_env cem_5_iterations double_samples
