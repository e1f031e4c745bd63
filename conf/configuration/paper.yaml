# @package _global_
# The paper's planner: random shooting on the learned predictors with the authors' TTC cost
# (conf/planner/mpc_paper.yaml) at the default n and h.
configuration: paper
defaults:
  - override /planner: mpc_paper
