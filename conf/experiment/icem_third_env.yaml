# @package _global_
# iCEM at h=3, one iteration of 8 samples, with the stable handling envelope term.
defaults:
  - /planner/cost/terms@planner.cost.terms.envelope: envelope
  - override /planner: icem

n: 8
h: 3
planner:
  optimizer:
    iterations: 1
