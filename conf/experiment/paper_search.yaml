# @package _global_
# The paper's search (random shooting, n=30, h=3) with this project's TTC cost.
defaults:
  - override /planner: mpc

n: 30
h: 3
