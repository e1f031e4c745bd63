# @package _global_
# Full braking below a TTC threshold to a vehicle ahead (conf/planner/brake.yaml).
configuration: brake
defaults:
  - override /planner: brake
