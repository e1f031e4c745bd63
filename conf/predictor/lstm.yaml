# One LSTM layer over the normalised history window, a linear head on its last output.
kind: lstm
hidden: 64
epochs: 100
batch_size: 64
lr: 3.0e-3
