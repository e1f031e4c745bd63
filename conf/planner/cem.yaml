# CEM on the learned predictors: refit per-step action distributions to the best n // 3.
defaults:
  - planner_schema
  - _self_

name: cem
kind: mpc
optimizer: cem
cem_iterations: 3
