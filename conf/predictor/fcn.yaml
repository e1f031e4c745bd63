# Three fully connected layers (ReLU) over the flattened, normalised history window.
defaults:
  - predictor_schema
  - _self_

kind: fcn
hidden: 64
epochs: 30
lr: 1.0e-3
