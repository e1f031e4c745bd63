#!/usr/bin/env bash
# Calibration of ensemble predictors: `predictor=ensemble` over linreg and fcn members, deterministic
# (sigma = the members' spread) and probabilistic (Gaussian heads), trained on one warm-up buffer by
# one train_predictors multirun (MLflow on); one table of how often validation targets fall within
# 1 and 2 predicted sigma (a calibrated Gaussian: 0.683 and 0.954), the Gaussian NLL and the mean's
# MSE (`python -m pipeline.summary --metrics`), published as docs/results/$PAGE.md.
#
#   bash benchmarks/ensemble_calibration.sh
#
# Settings, from the environment: WARMUP_EPISODES (50), MEMBERS (5), OUT (outputs/benchmarks/$PAGE),
# PAGE (ensemble_calibration), RESULTS_DIR (docs/results).
set -euo pipefail
cd "$(dirname "$0")/.."
PAGE=${PAGE:-ensemble_calibration}
OUT=${OUT:-outputs/benchmarks/$PAGE}
mkdir -p "$OUT"  # its own MLflow store: the pairs it trains stay out of the main store's registry
export MLFLOW_TRACKING_URI=${MLFLOW_TRACKING_URI:-sqlite:///$OUT/mlflow.db}
PATHS=(paths.data_dir="$OUT/data" paths.output_dir="$OUT/outputs")

python -m stages.warmup_collect "${PATHS[@]}" episodes="${WARMUP_EPISODES:-50}" hydra.run.dir="$OUT/runs/warmup"
# each job its own pair folder (predictor.kind names it); jobs are numbered base-major, as swept
python -m stages.train_predictors -m "${PATHS[@]}" predictor=ensemble predictor.members="${MEMBERS:-5}" \
    predictor.base=linreg,fcn predictor.probabilistic=false,true \
    'predictor.kind=ensemble-${predictor.base}-p${predictor.probabilistic}' hydra.sweep.dir="$OUT/train"
KEYS=()
for agent in cav hdv; do
    KEYS+=("${agent}_val_coverage_1sigma" "${agent}_val_coverage_2sigma" "${agent}_val_nll" "${agent}_val_mse")
done
python -m pipeline.summary --page "$PAGE" --metrics "${KEYS[@]}" --rows "linreg deterministic=$OUT/train/0" \
    "linreg Gaussian=$OUT/train/1" "fcn deterministic=$OUT/train/2" "fcn Gaussian=$OUT/train/3" \
    --command "$(for v in WARMUP_EPISODES MEMBERS; do [ -z "${!v:-}" ] || printf "%s='%s' " "$v" "${!v}"; done)bash benchmarks/ensemble_calibration.sh" \
    ${RESULTS_DIR:+--results-dir "$RESULTS_DIR"}
