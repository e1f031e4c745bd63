#!/usr/bin/env bash
# The same 12-job sweep (speed 15/20/25 x seed 0-3, h=1, one linreg pair) through a local Ray
# cluster and through the default joblib launcher, each job an MLflow run; one table pairs the Ray
# row with the joblib row episode by episode (they must agree: +0, p=1) and the wall time of each
# is printed. Published as docs/results/$PAGE.md.
#
#   bash benchmarks/launchers.sh
#
# Settings, from the environment: EPISODES (a job, 10), WARMUP_EPISODES (for the pair, 50), OUT (outputs/benchmarks/$PAGE),
# PAGE (launchers), RESULTS_DIR (docs/results). The Ray head gets its own HOME (its auth token),
# temp dir and port under $OUT, and is stopped on exit.
set -euo pipefail
cd "$(dirname "$0")/.."
PAGE=${PAGE:-launchers}
OUT=${OUT:-outputs/benchmarks/$PAGE}
mkdir -p "$OUT/home"
OUT=$(cd "$OUT" && pwd)
GRID=(speed=15,20,25 seed=0,1,2,3 h=1 predictor=linreg episodes="${EPISODES:-10}" paths.data_dir="$OUT/data")
export RAY_USAGE_STATS_ENABLED=0 RAY_AUTH_MODE=token RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0

python -m stages.warmup_collect paths.data_dir="$OUT/data" paths.output_dir="$OUT/train" episodes="${WARMUP_EPISODES:-50}" \
    hydra.run.dir="$OUT/runs/warmup"
python -m stages.train_predictors paths.data_dir="$OUT/data" paths.output_dir="$OUT/train" predictor=linreg \
    predictor.artifact="$OUT/models/linreg" hydra.run.dir="$OUT/runs/train"

port=$(python -c "import socket; s = socket.socket(); s.bind(('127.0.0.1', 0)); print(s.getsockname()[1])")
ray_tmp=$(mktemp -d /tmp/ray.XXXXXX)
HOME="$OUT/home" ray get-auth-token --generate >/dev/null
HOME="$OUT/home" ray start --head --node-ip-address=127.0.0.1 --port="$port" --num-cpus=2 --include-dashboard=false \
    --disable-usage-stats --temp-dir="$ray_tmp"
trap 'HOME="$OUT/home" ray stop --force >/dev/null 2>&1 || true' EXIT
start=$SECONDS
HOME="$OUT/home" python -m stages.plan_eval -m hydra/launcher=ray hydra.launcher.ray.init.address="127.0.0.1:$port" "${GRID[@]}" \
    paths.models_dir="$OUT/models" paths.output_dir="$OUT/ray" hydra.sweep.dir="$OUT/ray/sweep"
ray_s=$((SECONDS - start))
HOME="$OUT/home" ray stop --force >/dev/null
start=$SECONDS
python -m stages.plan_eval -m "${GRID[@]}" paths.models_dir="$OUT/models" paths.output_dir="$OUT/joblib" hydra.sweep.dir="$OUT/joblib/sweep"
joblib_s=$((SECONDS - start))
echo "wall time of the 12 jobs: ray ${ray_s} s, joblib ${joblib_s} s (cluster start excluded)"
python -m pipeline.summary --rows "joblib=$OUT/joblib/sweep" "ray=$OUT/ray/sweep" --reference joblib --page "$PAGE" \
    --command "${EPISODES:+EPISODES='$EPISODES' }${WARMUP_EPISODES:+WARMUP_EPISODES='$WARMUP_EPISODES' }bash benchmarks/launchers.sh" ${RESULTS_DIR:+--results-dir "$RESULTS_DIR"}
