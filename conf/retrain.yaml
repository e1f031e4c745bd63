# retrain: refit on warm-up + planning experience, compare before/after (same seeds).
defaults:
  - config
  - _self_

stage: retrain
retrain:
  from_scratch: false
  epochs: 30
  lr: 1.0e-3
