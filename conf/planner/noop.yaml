# Baseline: keep/keep every step (scores 0: the scenarios are crash-imminent).
defaults:
  - planner_schema
  - _self_

name: noop
kind: noop
