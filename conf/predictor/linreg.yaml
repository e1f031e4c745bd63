# One linear layer over the flattened, normalised history window.
kind: linreg
epochs: 100
batch_size: 64
lr: 1.0e-2
