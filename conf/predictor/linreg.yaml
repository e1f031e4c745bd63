# One linear layer over the flattened, normalised history window.
kind: linreg      # the name of the pair: its folder, its registered MLflow model
net:
  _target_: pipeline.predictors.models.LinReg
epochs: 100
batch_size: 64
lr: 1.0e-2
loss_steps: 1    # the loss of the model's own K-step open-loop rollout (1: the one-step MSE)
