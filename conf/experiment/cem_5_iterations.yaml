# @package _global_
# The default planner (escape) with 5 CEM iterations instead of 3.
defaults:
  - override /planner: escape

planner:
  optimizer:
    iterations: 5
