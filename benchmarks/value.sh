#!/usr/bin/env bash
# The learned terminal value against the default planner without it, on the same fresh episodes.
# Per preset: the default method's pipeline as the DVC pipeline runs it (random warm-up, the fcn
# pair, one round of retraining on planning experience), `train_value` on the warm-up and that
# experience, then plan_eval multiruns on the same episodes (MLflow on): the default planner,
# and the default planner with `+planner/terminal_value=learned` (one a value). One table per preset
# (`python -m pipeline.summary`: Wilson intervals, the exact McNemar test against the default,
# decision p50 / p99), published as docs/results/$PAGE.md; the value's honesty on its held-out
# episodes (Spearman's rho of predicted against realised remaining cost) as docs/results/${PAGE}_fit.md.
#
#   bash benchmarks/value.sh [OVERRIDE ...]     (overrides for every stage)
#
# Settings, from the environment: PRESETS (presets, `default` or an experiment such as `hard`;
# "default hard"), WEIGHT (planner.terminal_value.weight; unset: conf/planner/terminal_value/learned.yaml's),
# SPREAD (planner.terminal_value.spread, the ensemble's disagreement added per unit; unset: the
# config's), VALUE_ARGS (overrides for train_value alone, e.g. "value.experience=false"), PLAN_ARGS
# (overrides for the value rows' plan_eval alone, e.g. "planner.optimizer.iterations=2": the
# default row stays the default), VALUE_SEEDS (train_value's seeds, e.g. "0 1 2": one value learned
# per seed from the same buffers, each its own row, so a gain can be told from the luck of one
# training run; default: one value at the stages' seed), JOBS (presets run at the same time, 1:
# their decision times are not shared with another job), SPEED (25), EPISODES (300), SEED
# (plan_eval's seed, 1: episodes no warm-up, collection or training uses), WARMUP_EPISODES (50),
# COLLECT_EPISODES (planning episodes a speed in the retraining round, 30), MAIN_JOBS ("PRESET=FOLDER
# ...": that preset's chain is the main job already run in FOLDER, by scripts/main.sh or
# scripts/hard.sh: its warm-up, its retrained pair, and the experience the default planner wrote
# there, from plan_eval, the retraining rounds and plan_eval of the retrained pair), OUT
# (outputs/benchmarks/$PAGE), PAGE (value), RESULTS_DIR (docs/results), CEILINGS ("PRESET=FILE ...":
# a calibration JSON of that preset's evaluation episodes, `python -m benchmarks.calibration --seed
# $SEED --speeds $SPEED --seeds $EPISODES --reactive 0 --out FILE` with `--families mixed` or
# `--preset hard`; every row of the preset against that reacting driver's ceiling, episode by
# episode, by `python -m benchmarks.ceiling_gap`, published as docs/results/${PAGE}_ceiling_<preset>.md),
# VALUE_EXPERIENCE ("PRESET=FOLDER ...": experience buffers plan_eval wrote in FOLDER, e.g. the
# retrained pair's planning at a seed no evaluation uses, `python -m stages.plan_eval -m
# speed=15,20,25 predictor.artifact=<pair> seed=300 episodes=400 paths.experience_dir=FOLDER`, that
# the preset's values learn from besides the chain's own; its pair is not retrained on them),
# VALUES ("PRESET=FOLDER ...": that preset's value rows use the values another run of this script
# learned, FOLDER being that run's preset folder, e.g. outputs/benchmarks/<page>/default, whose
# models/value-seed<S> and runs/value-seed<S> hold every VALUE_SEEDS entry's value and its training
# run; the preset learns none of its own: how values learned on one preset plan on another).
# Each preset's values are also scored where the planner reads them, at the pair's predicted end
# states of the default row's episodes (`python -m benchmarks.value_horizon`), as
# docs/results/${PAGE}_horizon_<preset>.md.
set -euo pipefail
cd "$(dirname "$0")/.."
settings=""  # the settings given, for the results page's command
for var in PRESETS JOBS WEIGHT SPREAD VALUE_ARGS PLAN_ARGS VALUE_SEEDS SPEED EPISODES SEED WARMUP_EPISODES COLLECT_EPISODES MAIN_JOBS PAGE CEILINGS VALUE_EXPERIENCE VALUES; do
    [ -z "${!var+set}" ] || settings+="$var='${!var}' "
done
PRESETS=${PRESETS:-default hard}
read -r -a VALUE_OVERRIDES <<< "${VALUE_ARGS:-}"
read -r -a PLAN_OVERRIDES <<< "${PLAN_ARGS:-}"
VALUE_SEED_LIST=("")  # each value's training seed; "": the stages' own
read -r -a seeds <<< "${VALUE_SEEDS:-}"
if [ "${#seeds[@]}" -gt 0 ]; then
    VALUE_SEED_LIST=()
    for seed in "${seeds[@]}"; do  # checked before any run
        [[ "$seed" =~ ^[0-9]+$ ]] || { echo "value.sh: VALUE_SEEDS entry $seed is not a non-negative integer seed" >&2; exit 1; }
        [[ " ${VALUE_SEED_LIST[*]} " != *" $seed "* ]] || { echo "value.sh: VALUE_SEEDS names seed $seed twice" >&2; exit 1; }
        VALUE_SEED_LIST+=("$seed")
    done
fi
value_name() { echo "value${1:+-seed$1}"; }  # a value's folder under models/, runs/ and eval/, from its seed
PAGE=${PAGE:-value}
OUT=${OUT:-outputs/benchmarks/$PAGE}
for preset in $PRESETS; do  # every name checked before any run
    [ "$preset" = default ] || [ -f "conf/experiment/$preset.yaml" ] || {
        echo "value.sh: $preset is neither default nor conf/experiment/$preset.yaml" >&2
        exit 1
    }
done
# "PRESET=PATH ..." settings, every entry checked before any run: into the array named $2, PRESET
# -> PATH made absolute (the experience folder links to what it names); $3 checks a PATH, $4 says
# what an entry must be.
preset_paths() {
    local -n into=$2
    local pair preset path
    for pair in ${!1:-}; do
        preset=${pair%%=*} path=${pair#*=}
        [ "$pair" != "$preset" ] && "$3" "$path" || { echo "value.sh: $1 entry $pair is not PRESET=$4" >&2; exit 1; }
        into[$preset]=$(cd "$(dirname "$path")" && pwd)/$(basename "$path")
    done
}
is_main_job() { [ -f "$1/dvc.yaml" ] && [ -d "$1/data/dvc-experience" ]; }
is_file() { [ -f "$1" ]; }
has_buffers() { compgen -G "$1/*.parquet" >/dev/null; }
has_values() {  # every VALUE_SEEDS entry's published value and its training run's metrics
    local seed
    for seed in "${VALUE_SEED_LIST[@]}"; do
        [ -f "$1/models/$(value_name "$seed")/manifest.json" ] && [ -f "$1/runs/$(value_name "$seed")/metrics.json" ] || return 1
    done
}
declare -A MAIN_JOB=() CEILING=() EXTRA=() LEARNED=()
preset_paths MAIN_JOBS MAIN_JOB is_main_job "FOLDER with FOLDER a main job's checkout (dvc.yaml, data/dvc-experience)"
preset_paths CEILINGS CEILING is_file "FILE with FILE a calibration JSON (python -m benchmarks.calibration --seed S --reactive 0 --out FILE)"
preset_paths VALUE_EXPERIENCE EXTRA has_buffers "FOLDER with FOLDER holding experience buffers (*.parquet, written by plan_eval)"
preset_paths VALUES LEARNED has_values "FOLDER with FOLDER another run's preset folder holding models/value-seed<S>/manifest.json and runs/value-seed<S>/metrics.json for every VALUE_SEEDS entry"
values_dir() { echo "${LEARNED[$1]:-$OUT/$1}"; }  # values_dir PRESET: where its values are, learned by it or in VALUES' folder
value_label() {  # value_label PRESET SEED: a value's row name in the fit and horizon tables
    local from=${LEARNED[$1]:-}
    echo "$1${2:+ seed $2}${from:+ (learned in $(basename "$(dirname "$from")")/$(basename "$from"))}"
}
mkdir -p "$OUT"  # its own MLflow store: the pairs it trains stay out of the main store's registry
export MLFLOW_TRACKING_URI=${MLFLOW_TRACKING_URI:-sqlite:///$OUT/mlflow.db}

run_preset() {  # the pipeline, the values and the evaluations of one preset, under $OUT/<preset>
    local preset=$1 dir="$OUT/$1"
    local args=(paths.data_dir="$dir/data" paths.output_dir="$dir/outputs" "${OVERRIDES[@]}")
    [ "$preset" = default ] || args+=("+experiment=$preset")
    local pair="$dir/models/fcn" retrained="$dir/models/fcn-retrained"
    local warmup=(paths.warmup_buffer="$dir/data/warmup.parquet") job=${MAIN_JOB[$preset]:-}
    if [ -n "$job" ]; then  # the main job's chain: its buffers linked into one experience folder, its pair used as it is
        retrained="$job/outputs/models/fcn-retrained" warmup=(paths.warmup_buffer="$job/data/warmup.parquet")
        mkdir -p "$dir/data/experience"
        for stage in plan_eval retrain plan_eval_retrained; do
            for buffer in "$job/data/dvc-experience/$stage"/*.parquet; do
                [ -e "$buffer" ] || continue  # a stage that wrote none
                ln -sfn "$buffer" "$dir/data/experience/$stage-$(basename "$buffer")"
            done
        done
        compgen -G "$dir/data/experience/*.parquet" >/dev/null || {
            echo "value.sh: $job/data/dvc-experience holds no experience of plan_eval, retrain or plan_eval_retrained" >&2
            return 1
        }
    else
        python -m stages.warmup_collect "${args[@]}" "${warmup[@]}" episodes="${WARMUP_EPISODES:-50}" hydra.run.dir="$dir/runs/warmup"
        python -m stages.train_predictors "${args[@]}" "${warmup[@]}" predictor.artifact="$pair" hydra.run.dir="$dir/runs/train"
        python -m stages.retrain "${args[@]}" "${warmup[@]}" predictor.artifact="$pair" retrain.artifact="$retrained" retrain.replace=true \
            retrain.collect_episodes="${COLLECT_EPISODES:-30}" retrain.eval_episodes=0 paths.experience_dir="$dir/data/experience" \
            hydra.run.dir="$dir/runs/retrain"
    fi
    if [ -n "${EXTRA[$preset]:-}" ]; then  # after the chain: the values learn from it, the pair was not retrained on it
        for buffer in "${EXTRA[$preset]}"/*.parquet; do ln -sfn "$buffer" "$dir/data/experience/extra-$(basename "$buffer")"; done
    fi
    local seed name values_dir
    values_dir=$(values_dir "$preset")
    if [ -z "${LEARNED[$preset]:-}" ]; then  # else VALUES: learned already
        for seed in "${VALUE_SEED_LIST[@]}"; do  # no seed override for "": the stages' seed
            name=$(value_name "$seed")
            python -m stages.train_value "${args[@]}" "${warmup[@]}" paths.experience_dir="$dir/data/experience" \
                value.artifact="$dir/models/$name" "${VALUE_OVERRIDES[@]}" ${seed:+"seed=$seed"} hydra.run.dir="$dir/runs/$name"
        done
    fi
    local eval_args=("${args[@]}" hydra/launcher=basic predictor.artifact="$retrained" speed="${SPEED:-25}" episodes="${EPISODES:-300}"
                     seed="${SEED:-1}")
    python -m stages.plan_eval -m "${eval_args[@]}" hydra.sweep.dir="$dir/eval/default" paths.experience_dir="$dir/eval/default/experience"
    for seed in "${VALUE_SEED_LIST[@]}"; do
        name=$(value_name "$seed")
        python -m stages.plan_eval -m "${eval_args[@]}" +planner/terminal_value=learned value.artifact="$values_dir/models/$name" \
            ${WEIGHT:+"planner.terminal_value.weight=$WEIGHT"} ${SPREAD:+"planner.terminal_value.spread=$SPREAD"} "${PLAN_OVERRIDES[@]}" \
            hydra.sweep.dir="$dir/eval/$name" paths.experience_dir="$dir/eval/$name/experience"
    done
    local values=()  # each value where the planner reads it: at the pair's predicted end states of the default row's episodes
    for seed in "${VALUE_SEED_LIST[@]}"; do values+=("$(value_label "$preset" "$seed")=$values_dir/models/$(value_name "$seed")"); done
    python -m benchmarks.value_horizon --pair "$retrained" --values "${values[@]}" --buffers "$dir/eval/default/experience" \
        --page "${PAGE}_horizon_$preset" --command "${settings}bash benchmarks/value.sh ${OVERRIDES[*]}" \
        ${RESULTS_DIR:+--results-dir "$RESULTS_DIR"} "${args[@]}"
}

value_rows() {  # the preset's value rows for a report: "LABEL=FOLDER" of each value's evaluation
    local seed
    for seed in "${VALUE_SEED_LIST[@]}"; do echo "default + terminal value${seed:+ (value seed $seed)}=$OUT/$1/eval/$(value_name "$seed")"; done
}

OVERRIDES=("$@")
GROUPS_ARGS=() TITLES=() FITS=() PIDS=()
for preset in $PRESETS; do
    if [ "${JOBS:-1}" -gt 1 ]; then
        run_preset "$preset" & PIDS+=($!)
    else
        run_preset "$preset"
    fi
    mapfile -t rows < <(value_rows "$preset")
    GROUPS_ARGS+=(--rows "default=$OUT/$preset/eval/default" "${rows[@]}")
    TITLES+=("$preset")
    for seed in "${VALUE_SEED_LIST[@]}"; do  # the fit table: one row a value, named by its preset (and seed)
        FITS+=("$(value_label "$preset" "$seed")=$(values_dir "$preset")/runs/$(value_name "$seed")")
    done
done
for pid in "${PIDS[@]}"; do wait "$pid"; done  # a preset that failed stops the script here (set -e)
python -m pipeline.summary "${GROUPS_ARGS[@]}" --titles "${TITLES[@]}" --reference default --page "$PAGE" \
    --command "${settings}bash benchmarks/value.sh $*" ${RESULTS_DIR:+--results-dir "$RESULTS_DIR"}
for preset in $PRESETS; do  # against a reacting driver's ceiling on the same episodes
    [ -n "${CEILING[$preset]:-}" ] || continue
    mapfile -t rows < <(value_rows "$preset")
    python -m benchmarks.ceiling_gap --ceiling "${CEILING[$preset]}" --rows "default=$OUT/$preset/eval/default" "${rows[@]}" --page "${PAGE}_ceiling_$preset" \
        --command "${settings}bash benchmarks/value.sh $*" ${RESULTS_DIR:+--results-dir "$RESULTS_DIR"}
done
python -m pipeline.summary --rows "${FITS[@]}" --metrics val_spearman_rho val_step_cost_spearman_rho val_crash_brier val_episodes \
    val_rows train_episodes train_rows --page "${PAGE}_fit" --command "${settings}bash benchmarks/value.sh $*" \
    ${RESULTS_DIR:+--results-dir "$RESULTS_DIR"}
