# Random shooting on copies of the true simulator: the ceiling at this n, h.
defaults:
  - planner_schema
  - _self_

name: oracle
kind: oracle
optimizer: random_shooting
