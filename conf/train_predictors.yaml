# train_predictors: fit f_CAV(X, A) and f_HDV(X) on the warm-up buffer (Algorithm 1, #2).
defaults:
  - config
  - _self_

stage: train_predictors
