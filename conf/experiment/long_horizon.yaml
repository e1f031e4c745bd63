# @package _global_
# A 10-step plan with a 10-step keep/keep tail and the 9 hold-one-action sequences.
defaults:
  - override /planner: mpc   # random shooting

h: 10
planner:
  cost:
    tail_steps: 10
  optimizer:
    constant_candidates: true
