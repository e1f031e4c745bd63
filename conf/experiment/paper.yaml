# @package _global_
# The paper's method: random shooting, n=30, h=3, the linear-regression pair, the authors' TTC
defaults:
  - override /planner: mpc_paper
  - override /predictor: linreg

n: 30
h: 3
episodes: 20
