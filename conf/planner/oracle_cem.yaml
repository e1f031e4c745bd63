# CEM on copies of the true simulator.
defaults:
  - planner_schema
  - _self_

name: oracle_cem
kind: oracle
optimizer: cem
cem_iterations: 3
