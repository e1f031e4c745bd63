# @package _global_
# The default planner (escape) planning the paper's 3 steps (its keep/keep tail kept).
defaults:
  - override /planner: escape

h: 3
