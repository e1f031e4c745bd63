# CEM on copies of the true simulator.
name: oracle_cem
kind: oracle
optimizer: cem
cem_iterations: 3
