# One LSTM layer over the normalised history window, a linear head on its last output.
kind: lstm      # the name of the pair: its folder, its registered MLflow model
net:
  _target_: pipeline.predictors.models.LSTM
  hidden: 64   # hidden units
epochs: 100
batch_size: 64
lr: 3.0e-3
loss_steps: 1    # the loss of the model's own K-step open-loop rollout (1: the one-step MSE)
