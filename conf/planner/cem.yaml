# CEM on the learned predictors: refit per-step action distributions to the best n // 3.
defaults:
  - mpc
  - override optimizer: cem
  - _self_

name: cem
