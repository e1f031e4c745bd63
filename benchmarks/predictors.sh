#!/usr/bin/env bash
# Predictor kinds trained on the same warm-up buffer: one train_predictors multirun (one job a kind,
# MLflow on), then one table of their validation errors from the runs' metrics.json
# (`python -m pipeline.summary --metrics`), published as docs/results/$PAGE.md.
#
#   bash benchmarks/predictors.sh [KIND ...]      (default: linreg fcn lstm)
#
# Settings, from the environment: WARMUP_EPISODES (50), OUT (outputs/benchmarks/$PAGE),
# PAGE (predictors), RESULTS_DIR (docs/results).
set -euo pipefail
cd "$(dirname "$0")/.."
KINDS=("$@")
[ ${#KINDS[@]} -gt 0 ] || KINDS=(linreg fcn lstm)
PAGE=${PAGE:-predictors}
OUT=${OUT:-outputs/benchmarks/$PAGE}
mkdir -p "$OUT"  # its own MLflow store: the pairs it trains stay out of the main store's registry
export MLFLOW_TRACKING_URI=${MLFLOW_TRACKING_URI:-sqlite:///$OUT/mlflow.db}
PATHS=(paths.data_dir="$OUT/data" paths.output_dir="$OUT/outputs")

start=$SECONDS
python -m stages.warmup_collect "${PATHS[@]}" episodes="${WARMUP_EPISODES:-50}" hydra.run.dir="$OUT/runs/warmup"
warmup=$((SECONDS - start))
python -m stages.train_predictors -m "${PATHS[@]}" predictor="$(IFS=,; echo "${KINDS[*]}")" hydra.sweep.dir="$OUT/train"
echo "warm-up ${warmup} s, training ${KINDS[*]} $((SECONDS - start - warmup)) s (one job a kind, two at a time)"
ROWS=()
for i in "${!KINDS[@]}"; do ROWS+=("${KINDS[$i]}=$OUT/train/$i"); done  # Hydra numbers the jobs in the sweep's order
python -m pipeline.summary --rows "${ROWS[@]}" --page "$PAGE" \
    --metrics cav_val_mse hdv_val_mse cav_pos_rmse_1step_m hdv_pos_rmse_1step_m cav_pos_err_10step_m hdv_pos_err_10step_m \
    --command "${WARMUP_EPISODES:+WARMUP_EPISODES='$WARMUP_EPISODES' }bash benchmarks/predictors.sh $*" \
    ${RESULTS_DIR:+--results-dir "$RESULTS_DIR"}
