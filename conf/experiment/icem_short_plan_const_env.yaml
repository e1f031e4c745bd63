# @package _global_
# icem_short_plan_env with 2 samples over 2 iterations beside the 9 hold-one-action sequences.
defaults:
  - icem_short_plan_env

n: 2
planner:
  optimizer:
    iterations: 2
    constant_candidates: true
