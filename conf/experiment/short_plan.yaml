# @package _global_
# A 4-step plan with a 12-step keep/keep tail and the 9 hold-one-action sequences.
defaults:
  - override /planner: mpc   # random shooting

h: 4
planner:
  cost:
    tail_steps: 12
  optimizer:
    constant_candidates: true
