#!/usr/bin/env bash
# The default method on the hard preset (every family, 8 background drivers, noisy sensing),
# trained the way the main job trains it but on the hard preset's own warm-up, against the paper's
# method, the short plans and the references on the same episodes; published as
# docs/results/hard.md.
#
#   bash scripts/hard.sh      (settings: JOB, the hard main job's clone, default outputs/hard-job;
#                              SPEEDS 25; EPISODES 100 a speed; SEED 2, which the job never evaluates)
#
# The hard main job is the main job's own chain (`dvc repro`) in a clone whose `mixed` scenario
# carries the hard preset's keys (`dvc exp run -S` cannot set them); it is made when $JOB holds no
# retrained pair, about 8 minutes on 2 cores. The comparison takes about 15 more.
set -euo pipefail
cd "$(dirname "$0")/.."
settings=""  # the settings given, for the results page's command
for var in JOB SPEEDS EPISODES SEED; do
    [ -z "${!var+set}" ] || settings+="$var='${!var}' "
done
JOB=${JOB:-outputs/hard-job}
MODELS="$JOB/outputs/models"
if [ ! -f "$MODELS/fcn-retrained/manifest.json" ]; then
    if [ -e "$JOB" ]; then
        echo "error: $JOB holds no retrained pair ($MODELS/fcn-retrained): an interrupted run? Move it away and run again" >&2
        exit 1
    fi
    git clone -q . "$JOB"
    printf 'traffic_vehicles: 8\nsensor_noise_pos_m: 0.2\nsensor_noise_vel_mps: 0.2\n' >> "$JOB/conf/scenario/mixed.yaml"
    (cd "$JOB" && dvc repro)
fi
OUT=outputs/hard
COMMON=(speed="${SPEEDS:-25}" episodes="${EPISODES:-100}" seed="${SEED:-2}")
ROWS=()
row() {  # row LABEL EXPERIMENTS OVERRIDE...: one multirun over the speeds, one table row
    local label=$1 experiments=$2
    shift 2
    python -m stages.plan_eval -m "+experiment=[$experiments]" "${COMMON[@]}" "$@" \
        hydra.sweep.dir="$OUT/$label" paths.experience_dir="data/hard/compare/$label"
    ROWS+=("$label=$OUT/$label")
}
row default hard predictor.artifact="$MODELS/fcn-retrained"
row default_before_retraining hard predictor.artifact="$MODELS/fcn"
row paper hard,paper predictor.artifact="$MODELS/linreg"
row short_plan_env hard,short_plan_env predictor.artifact="$MODELS/fcn-retrained"
row icem_short_plan_env hard,icem_short_plan_env predictor.artifact="$MODELS/fcn-retrained"
row brake hard planner=brake
row cc_driver hard planner=cc_driver
python -m pipeline.summary --rows "${ROWS[@]}" --reference paper --page hard --command "${settings}bash scripts/hard.sh"
