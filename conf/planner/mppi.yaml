# MPPI on the learned predictors (softmax-weighted categorical updates, warm-started).
defaults:
  - mpc
  - override optimizer: mppi
  - _self_

name: mppi
