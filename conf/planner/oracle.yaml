# Random shooting on copies of the true simulator: the ceiling at this n, h.
name: oracle
kind: oracle
optimizer: random_shooting
