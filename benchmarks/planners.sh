#!/usr/bin/env bash
# Planner configurations on the same episodes: one plan_eval multirun (one job a speed, MLflow on)
# per configuration and predictor, then one table from the runs' folders, every row paired with the
# first (`python -m pipeline.summary`), published as docs/results/$PAGE.md.
#
#   bash benchmarks/planners.sh [CONFIG ...]
#
# A CONFIG is an experiment (conf/experiment/CONFIG.yaml), a planner (conf/planner/CONFIG.yaml:
# planner=CONFIG), or `default` (the defaults). Model-free planners (cc_driver, aeb, brake, idm,
# noop) run once, whatever PREDICTORS says. Settings, from the environment:
#   PRESET       an experiment that sets the scenario (e.g. hard); empty: the default scenario
#   PREDICTORS   predictor kinds, each planned with in turn (default: fcn)
#   MODELS       the folder holding a <kind>/ pair per predictor (default: the preset's paths.models_dir)
#   EXTRA        overrides for every row (e.g. "scenario=side_left", "n=30 h=3")
#   SPEEDS EPISODES SEED   swept speeds (15,20,25), episodes a speed (100), plan_eval's seed (0)
#   EPISODES_<CONFIG>      episodes a speed of that row alone: the first of the same episodes
#                (e.g. EPISODES_oracle=20; the table pairs it with the first row on those)
#   OUT          where the sweeps go (outputs/benchmarks/$PAGE); PAGE (planners); RESULTS_DIR (docs/results)
set -euo pipefail
cd "$(dirname "$0")/.."
settings=""  # the settings given, for the results page's command
for var in PRESET PREDICTORS MODELS EXTRA SPEEDS EPISODES SEED PAGE $(compgen -v EPISODES_ || true); do
    [ -z "${!var+set}" ] || settings+="$var='${!var}' "
done
CONFIGS=("$@")
[ ${#CONFIGS[@]} -gt 0 ] || CONFIGS=(paper_search long_horizon_cem long_horizon_env short_plan_env icem_short_plan_env default cc_driver aeb)
PRESET=${PRESET:-}
PREDICTORS=${PREDICTORS:-fcn}
PAGE=${PAGE:-planners}
OUT=${OUT:-outputs/benchmarks/$PAGE}
read -r -a EXTRA_ARGS <<< "${EXTRA:-}"
COMMON=(speed="${SPEEDS:-15,20,25}" seed="${SEED:-0}" ${MODELS:+paths.models_dir="$MODELS"} "${EXTRA_ARGS[@]}")
MODEL_FREE=" cc_driver aeb brake idm noop "

for config in "${CONFIGS[@]}"; do  # every name checked before any run
    [ "$config" = default ] || [ -f "conf/experiment/$config.yaml" ] || [ -f "conf/planner/$config.yaml" ] || {
        echo "planners.sh: $config is neither conf/experiment/$config.yaml, conf/planner/$config.yaml nor default" >&2
        exit 1
    }
done

ROWS=()
row() {  # row LABEL OVERRIDE...: one multirun over the speeds, one table row
    local label=$1 dir="$OUT/${1//\//-}" episodes="EPISODES_${config}"
    shift
    python -m stages.plan_eval -m "${COMMON[@]}" episodes="${!episodes:-${EPISODES:-100}}" "$@" \
        hydra.sweep.dir="$dir" paths.experience_dir="$dir/experience"
    ROWS+=("$label=$dir")
}
selection() {  # the +experiment selection of the preset and an experiment (either may be empty)
    local chosen="${PRESET}${PRESET:+${1:+,}}${1}"
    [ -z "$chosen" ] || echo "+experiment=[$chosen]"
}
for config in "${CONFIGS[@]}"; do
    if [ -f "conf/experiment/$config.yaml" ]; then
        for kind in $PREDICTORS; do row "$config/$kind" "$(selection "$config")" predictor="$kind"; done
    elif [[ "$MODEL_FREE" == *" $config "* ]]; then
        row "$config" $(selection "") planner="$config"
    else
        planner=()
        [ "$config" = default ] || planner=(planner="$config")
        for kind in $PREDICTORS; do row "$config/$kind" $(selection "") "${planner[@]}" predictor="$kind"; done
    fi
done
python -m pipeline.summary --rows "${ROWS[@]}" --reference "${ROWS[0]%%=*}" --page "$PAGE" \
    --command "${settings}bash benchmarks/planners.sh $*" ${RESULTS_DIR:+--results-dir "$RESULTS_DIR"}
