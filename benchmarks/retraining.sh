#!/usr/bin/env bash
# The retraining loop over several rounds: round 0 is the pair trained on the random warm-up; round
# k drives the planner with round k-1's pair (retrain.rounds=1, collection seed 100+k: never an
# evaluation seed) and refits on the warm-up plus every round's experience so far. Each round's pair
# is then evaluated on the same episodes (a plan_eval multirun over the speeds, MLflow on), and one
# table pairs every round with round 0 (`python -m pipeline.summary`), published as docs/results/$PAGE.md;
# each refit's prediction errors before and after, as docs/results/${PAGE}_fit.md.
#
#   bash benchmarks/retraining.sh [OVERRIDE ...]     (overrides for every stage, e.g. +experiment=hard)
#
# Settings, from the environment: ROUNDS (2), PREDICTOR (fcn), WARMUP_EPISODES (50),
# COLLECT_EPISODES (a speed, 100), EPISODES (evaluation episodes a speed, 100), SPEEDS (15,20,25),
# SEED (evaluation seed, 0), OUT (outputs/benchmarks/$PAGE), PAGE (retraining), RESULTS_DIR (docs/results).
set -euo pipefail
cd "$(dirname "$0")/.."
settings=""  # the settings given, for the results page's command
for var in ROUNDS PREDICTOR WARMUP_EPISODES COLLECT_EPISODES EPISODES SPEEDS SEED PAGE; do
    [ -z "${!var+set}" ] || settings+="$var='${!var}' "
done
ROUNDS=${ROUNDS:-2}
PREDICTOR=${PREDICTOR:-fcn}
SPEEDS=${SPEEDS:-15,20,25}
PAGE=${PAGE:-retraining}
OUT=${OUT:-outputs/benchmarks/$PAGE}
mkdir -p "$OUT"  # its own MLflow store: the pairs it trains stay out of the main store's registry
export MLFLOW_TRACKING_URI=${MLFLOW_TRACKING_URI:-sqlite:///$OUT/mlflow.db}
PATHS=(paths.data_dir="$OUT/data" paths.output_dir="$OUT/outputs" predictor="$PREDICTOR" "$@")
pair() { echo "$OUT/models/$PREDICTOR-r$1"; }

python -m stages.warmup_collect "${PATHS[@]}" episodes="${WARMUP_EPISODES:-50}" hydra.run.dir="$OUT/runs/warmup"
python -m stages.train_predictors "${PATHS[@]}" predictor.artifact="$(pair 0)" hydra.run.dir="$OUT/runs/train-r0"
for ((k = 1; k <= ROUNDS; k++)); do
    python -m stages.retrain "${PATHS[@]}" predictor.artifact="$(pair $((k - 1)))" retrain.artifact="$(pair $k)" \
        retrain.rounds=1 retrain.collect_seed=$((99 + k)) retrain.collect_episodes="${COLLECT_EPISODES:-100}" \
        retrain.collect_speeds="[$SPEEDS]" retrain.eval_episodes=0 hydra.run.dir="$OUT/runs/retrain-r$k"
done
ROWS=()
for ((k = 0; k <= ROUNDS; k++)); do
    python -m stages.plan_eval -m "${PATHS[@]}" predictor.artifact="$(pair $k)" speed="$SPEEDS" episodes="${EPISODES:-100}" \
        seed="${SEED:-0}" paths.experience_dir="$OUT/eval/r$k/experience" hydra.sweep.dir="$OUT/eval/r$k"
    ROWS+=("round $k=$OUT/eval/r$k")
done
python -m pipeline.summary --rows "${ROWS[@]}" --reference "round 0" --page "$PAGE" \
    --command "${settings}bash benchmarks/retraining.sh $*" ${RESULTS_DIR:+--results-dir "$RESULTS_DIR"}
FITS=()  # each round's prediction errors before and after its refit, on the same validation episodes
for ((k = 1; k <= ROUNDS; k++)); do FITS+=("round $k=$OUT/runs/retrain-r$k"); done
KEYS=()
for key in cav_pos_rmse_1step_m cav_pos_err_10step_m hdv_pos_rmse_1step_m hdv_pos_err_10step_m; do KEYS+=("before_$key" "after_$key"); done
[ ${#FITS[@]} -eq 0 ] || python -m pipeline.summary --rows "${FITS[@]}" --metrics merged_episodes "${KEYS[@]}" --page "${PAGE}_fit" \
    --command "${settings}bash benchmarks/retraining.sh $*" ${RESULTS_DIR:+--results-dir "$RESULTS_DIR"}
