#!/usr/bin/env bash
# The default method trained on the wet road (friction 0.6: warm-up, fcn pair and one retraining
# round, all wet), then the regulatory grids on the wet road with that pair beside the C&C driver
# and keep/keep, judged by the regulatory report; published as docs/results/regulatory_wet_pair.md.
# Everything it makes goes to data/wet-pair and outputs/wet-pair (about 15 minutes on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -e data/wet-pair ] || [ -e outputs/wet-pair ]; then
    echo "error: data/wet-pair or outputs/wet-pair exists (an earlier run): move it away and run again" >&2
    exit 1
fi
WET=(scenario.friction_coefficient=0.6 paths.data_dir=data/wet-pair paths.output_dir=outputs/wet-pair)
python -m stages.warmup_collect "${WET[@]}"
python -m stages.train_predictors "${WET[@]}"
python -m stages.retrain "${WET[@]}" paths.experience_dir=data/wet-pair/retrain retrain.eval_episodes=0
python -m stages.plan_eval -m +configuration=default,cc_driver,keep predictor.artifact=outputs/wet-pair/models/fcn-retrained \
    scenario=r157_cut_in,r157_cut_out,r157_lead_brake,ncap_ccrb "${WET[@]}" tracking.sweep_experiment=crash-avoidance/regulatory-wet-pair
python -m stages.regulatory_report "regulatory.experiments=[crash-avoidance/regulatory-wet-pair]" regulatory.page=regulatory_wet_pair \
    paths.data_dir=data/wet-pair paths.output_dir=outputs/wet-pair
