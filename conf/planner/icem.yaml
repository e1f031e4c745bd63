# iCEM on the learned predictors (warm-started, population decay, correlated sampling).
defaults:
  - mpc
  - override optimizer: icem
  - _self_

name: icem
