# @package _global_
# conf/experiment/envelope.yaml (long look-ahead CEM, predicted collisions scored as crashes, the
# stable handling envelope) with the fcn predictor pair.
configuration: envelope_fcn
defaults:
  - /experiment: envelope
  - override /predictor: fcn
