# Three fully connected layers (ReLU) over the flattened, normalised history window.
kind: fcn      # the name of the pair: its folder, its registered MLflow model
net:
  _target_: pipeline.predictors.models.FCN
  hidden: 64   # hidden units
epochs: 150
batch_size: 64
lr: 2.0e-3
loss_steps: 1    # the loss of the model's own K-step open-loop rollout (1: the one-step MSE)
