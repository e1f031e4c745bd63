# @package _global_
# icem_short_plan_env with 5 samples over 2 iterations.
defaults:
  - icem_short_plan_env

n: 5
planner:
  optimizer:
    iterations: 2
