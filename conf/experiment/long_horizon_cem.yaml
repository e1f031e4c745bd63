# @package _global_
# long_horizon's look-ahead (h=10, a 10-step keep/keep tail, the 9 hold-one-action sequences)
# searched with the cross-entropy method instead of one round of random shooting.
#   python -m stages.plan_eval -m +experiment=long_horizon_cem speed=15,20,25 episodes=100
# Measured (friction-limited physics, linreg of `bash scripts/main.sh`, family mixed, n=30, seeds
# of seed=0): success 98 / 91 / 52% at 15 / 20 / 25 m/s (long_horizon: 97 / 88 / 37%), crashes
# at-fault / road edge 0/2, 1/8, 11/36 (+1 follower at 25), decision p50 13 / 14 / 9 ms, p99
# 23 / 29 / 22 ms on a loaded 2-core machine. Short of the >= 95% goal at 20 and 25 m/s.
defaults:
  - long_horizon
  - override /planner: cem
