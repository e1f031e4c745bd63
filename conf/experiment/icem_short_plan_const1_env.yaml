# @package _global_
# icem_short_plan_env with 2 samples over 1 iteration beside the 9 hold-one-action sequences.
defaults:
  - icem_short_plan_env

n: 2
planner:
  optimizer:
    constant_candidates: true
