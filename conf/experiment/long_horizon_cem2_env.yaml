# @package _global_
# The default planner (escape) with 2 CEM iterations instead of 3.
defaults:
  - override /planner: escape

h: 10
planner:
  optimizer:
    iterations: 2
