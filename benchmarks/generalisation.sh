#!/usr/bin/env bash
# How far the learned predictors carry: a pair trained on the warm-up of every family (`all`)
# against one trained without family F (`all but F`), both tested on F at the warm-up speeds; and,
# for each speed outside the warm-up range, `all` against a pair whose warm-up also covers it, both
# tested on mixed at that speed. Every test is a plan_eval multirun (one job a speed, MLflow on); one
# table a family pairs the held-out row with `all` on the same episodes (`python -m pipeline.summary`),
# all published as docs/results/$PAGE.md.
#
#   bash benchmarks/generalisation.sh [OVERRIDE ...]   (plan_eval overrides, e.g. +experiment=long_horizon)
#
# Settings, from the environment: FAMILIES (to hold out; default every stochastic family: the grids are tests, not training data),
# PREDICTOR (fcn), WARMUP_EPISODES (a row, 50), SPEEDS (warm-up and test speeds, 15,20,25),
# OOD_SPEEDS (30; empty: none), EPISODES (a speed, 100), SEED (0), MATRIX (1: every `all but G` row
# on every family too, the whole train x test matrix; default 0: the held-out row only),
# OUT (outputs/benchmarks/$PAGE), PAGE (generalisation), RESULTS_DIR (docs/results).
set -euo pipefail
cd "$(dirname "$0")/.."
settings=""  # the settings given, for the results page's command
for var in FAMILIES PREDICTOR WARMUP_EPISODES SPEEDS OOD_SPEEDS EPISODES SEED MATRIX PAGE; do
    [ -z "${!var+set}" ] || settings+="$var='${!var}' "
done
ALL=$(python -c "from pipeline.sim.families import stochastic_families; print(' '.join(stochastic_families()))")
FAMILIES=${FAMILIES:-$ALL}
PREDICTOR=${PREDICTOR:-fcn}
SPEEDS=${SPEEDS:-15,20,25}
OOD_SPEEDS=${OOD_SPEEDS-30}
PAGE=${PAGE:-generalisation}
OUT=${OUT:-outputs/benchmarks/$PAGE}
mkdir -p "$OUT"  # its own MLflow store: the pairs it trains stay out of the main store's registry
export MLFLOW_TRACKING_URI=${MLFLOW_TRACKING_URI:-sqlite:///$OUT/mlflow.db}

train() {  # train NAME FAMILIES SPEEDS: a warm-up of those families and speeds, then its pair
    local dir="$OUT/$1" families=${2// /,}
    local paths=(paths.data_dir="$dir/data" paths.output_dir="$dir/outputs" predictor="$PREDICTOR")
    python -m stages.warmup_collect "${paths[@]}" episodes="${WARMUP_EPISODES:-50}" warmup.families="[$families]" \
        warmup.speeds="[$3]" hydra.run.dir="$dir/runs/warmup"
    python -m stages.train_predictors "${paths[@]}" hydra.run.dir="$dir/runs/train"
}
test_on() {  # test_on LABEL NAME SCENARIO SPEEDS: plan_eval of NAME's pair on SCENARIO, a row of the next table
    local label=$1 dir="$OUT/$2/on-$3-${4//,/-}"
    shift
    python -m stages.plan_eval -m paths.data_dir="$OUT/$1/data" paths.output_dir="$OUT/$1/outputs" predictor="$PREDICTOR" \
        scenario="$2" speed="$3" episodes="${EPISODES:-100}" seed="${SEED:-0}" "${PLAN[@]}" \
        paths.experience_dir="$dir/experience" hydra.sweep.dir="$dir"
    ROWS+=("$label=$dir")
}

PLAN=("$@")
train all "$ALL" "$SPEEDS"
GROUPS_ARGS=() TITLES=()
for family in $FAMILIES; do
    train "all-but-$family" "$(echo " $ALL " | sed "s/ $family / /" | xargs)" "$SPEEDS"
done
for family in $FAMILIES; do
    ROWS=()
    test_on all all "$family" "$SPEEDS"
    test_on "all but $family" "all-but-$family" "$family" "$SPEEDS"
    if [ "${MATRIX:-0}" = 1 ]; then
        for other in $FAMILIES; do
            [ "$other" = "$family" ] || test_on "all but $other" "all-but-$other" "$family" "$SPEEDS"
        done
    fi
    GROUPS_ARGS+=(--rows "${ROWS[@]}")
    TITLES+=("$family, $SPEEDS m/s")
done
for speed in ${OOD_SPEEDS//,/ }; do
    train "all-$speed" "$ALL" "$SPEEDS,$speed"
    ROWS=()
    test_on all all mixed "$speed"
    test_on "all +$speed m/s" "all-$speed" mixed "$speed"
    GROUPS_ARGS+=(--rows "${ROWS[@]}")
    TITLES+=("mixed, $speed m/s (outside the warm-up speeds)")
done
python -m pipeline.summary "${GROUPS_ARGS[@]}" --titles "${TITLES[@]}" --reference all --page "$PAGE" \
    --command "${settings}bash benchmarks/generalisation.sh $*" ${RESULTS_DIR:+--results-dir "$RESULTS_DIR"}
