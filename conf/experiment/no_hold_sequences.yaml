# @package _global_
# The default planner (escape) without the 9 hold-one-action sequences beside the samples.
defaults:
  - override /planner: escape

planner:
  optimizer:
    constant_candidates: false
