# Random shooting on the learned predictors (the paper's planner).
defaults:
  - planner_schema
  - _self_

name: mpc
kind: mpc
optimizer: random_shooting
