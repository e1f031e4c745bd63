# CEM on the learned predictors: refit per-step action distributions to the best n // 3.
name: cem
kind: mpc
optimizer: cem
cem_iterations: 3
