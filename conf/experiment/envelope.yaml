# @package _global_
# long_horizon_cem, plus a predicted collision scored as a crash (planner.crash_check) and the
# stable handling envelope: commands that ask the tyres for more than mu g cost 100 per step per
# m/s^2 of the excess (planner.envelope_cost; pipeline/planning/envelope.py). Without it, most
# 25 m/s failures were spins (full braking with the wheel turned).
#   python -m stages.plan_eval -m +experiment=envelope speed=15,20,25 episodes=100
# Measured (README, "Loss of yaw stability"): with the fcn pair retrained twice on planning
# experience, family mixed, 100 fresh episodes a speed (seed=1): 97 / 98 / 88% at 15 / 20 / 25 m/s
# against 95 / 95 / 79% without the envelope (pooled +4.7 points, McNemar p = 0.013); with the
# warm-up-only linreg pair of scripts/main.sh, seeds 0-99: 91 / 87 / 81% (without: 91 / 77 / 52%).
defaults:
  - long_horizon_cem

planner:
  crash_check: true
  envelope_cost: 100.0
