# @package _global_
# conf/experiment/envelope.yaml (long look-ahead CEM, predicted collisions scored as crashes, the
# stable handling envelope) with the fcn pair retrained on planning experience: the pair the
# retrain stage publishes beside the warm-up one (README, "Retraining on planning experience").
configuration: envelope_fcn
defaults:
  - /experiment: envelope
  - override /predictor: fcn
predictor:
  artifact: ${paths.models_dir}/fcn-retrained
