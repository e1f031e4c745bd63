#!/usr/bin/env bash
# Success against experience (docs/peers.md): train the model-free peers at every budget and
# training seed, drive each on the same fresh episodes with plan_eval (planner=sb3), then write
# the results page from the tracked runs. One job at a time, niced, one torch thread.
#
#   bash scripts/peers.sh [mixed|hard] [Hydra overrides added to every stage run]
#
# Budgets and seeds come from conf/experiment/peer_budgets.yaml (1e4 and 1e5 env steps, seeds
# 0-2; 1e6 with seed 0 here) and the evaluation protocol from conf/experiment/peer_eval.yaml.
# ALGORITHMS (ppo,dqn), REWARDS (sparse,ttc) and EXTRA_BUDGETS (e.g. 20000,30000,50000: more
# points of the curve, three seeds each) may be set in the environment.
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-mixed}"
shift || true
case "$preset" in
    mixed) experiments="" ;;
    hard) experiments=",hard" ;;
    *) echo "peers.sh: the preset must be mixed or hard, got '$preset'" >&2; exit 1 ;;
esac
algorithms="${ALGORITHMS:-ppo,dqn}"
rewards="${REWARDS:-sparse,ttc}"
export OMP_NUM_THREADS=1
stage() { nice -n 10 python -m "stages.$1" "${@:2}"; }

stage train_peer -m hydra/launcher=basic "+experiment=[peer_budgets$experiments]" "peer=$algorithms" "peer.reward=$rewards" "$@"
stage plan_eval -m hydra/launcher=basic "+experiment=[peer_eval$experiments]" "peer=$algorithms" "peer.reward=$rewards" "$@"
if [ -n "${EXTRA_BUDGETS:-}" ]; then
    stage train_peer -m hydra/launcher=basic "+experiment=[peer_budgets$experiments]" "peer=$algorithms" "peer.reward=$rewards" "peer.env_steps=$EXTRA_BUDGETS" "$@"
    stage plan_eval -m hydra/launcher=basic "+experiment=[peer_eval$experiments]" "peer=$algorithms" "peer.reward=$rewards" "peer.env_steps=$EXTRA_BUDGETS" "$@"
fi
stage train_peer -m hydra/launcher=basic "+experiment=[peer_budgets$experiments]" "peer=$algorithms" "peer.reward=$rewards" peer.env_steps=1000000 seed=0 "$@"
stage plan_eval -m hydra/launcher=basic "+experiment=[peer_eval$experiments]" "peer=$algorithms" "peer.reward=$rewards" peer.env_steps=1000000 peer.seed=0 "$@"
