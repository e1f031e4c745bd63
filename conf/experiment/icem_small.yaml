# @package _global_
# iCEM over 8 steps plus an 8-step tail: 2 samples and the 9 hold-one-action sequences, 2 iterations.
defaults:
  - override /planner: icem

n: 2
h: 8
planner:
  cost:
    tail_steps: 8
  optimizer:
    iterations: 2
    constant_candidates: true
