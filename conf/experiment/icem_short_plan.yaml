# @package _global_
# short_plan searched with warm-started iCEM: 10 samples, one iteration, no hold-one-action sequences.
defaults:
  - short_plan
  - override /planner: icem
n: 10
planner:
  optimizer:
    iterations: 1
    constant_candidates: false
