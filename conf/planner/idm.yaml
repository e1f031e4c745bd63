# Baseline: the CAV driven by highway-env's IDM/MOBIL through the same discrete actions.
defaults:
  - planner_schema
  - _self_

name: idm
kind: idm
