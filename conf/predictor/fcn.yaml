# Three fully connected layers (ReLU) over the flattened, normalised history window.
kind: fcn
hidden: 64
epochs: 150
batch_size: 64
lr: 2.0e-3
