# The paper's planner with the authors' cost: one circle per vehicle, d_s 2 m, lambda 0.3.
defaults:
  - mpc
  - override cost: paper
  - _self_

name: mpc_paper
