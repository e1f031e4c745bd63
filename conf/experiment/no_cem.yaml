# @package _global_
# The default planner (escape) searched by random shooting, at CEM's evaluations (3 x 30).
defaults:
  - override /planner: escape
  - override /planner/optimizer: random_shooting

n: 90
