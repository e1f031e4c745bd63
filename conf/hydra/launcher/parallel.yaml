# Local parallel sweeps: hydra-joblib-launcher, one process per core (this machine: 2).
# Back to sequential: hydra/launcher=basic.
defaults:
  - joblib

n_jobs: 2
backend: loky
prefer: processes
