# CEM on copies of the true simulator.
defaults:
  - oracle
  - override optimizer: cem
  - _self_

name: oracle_cem
