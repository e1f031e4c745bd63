# Random shooting on the learned predictors (the paper's planner).
name: mpc
kind: mpc
optimizer: random_shooting
