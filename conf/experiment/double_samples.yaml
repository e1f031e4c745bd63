# @package _global_
# The default planner (escape) with twice the samples per CEM iteration (n=60).
defaults:
  - override /planner: escape

n: 60
