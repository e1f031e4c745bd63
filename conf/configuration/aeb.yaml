# @package _global_
# Automatic emergency braking with a jerk-limited profile (conf/planner/aeb.yaml).
configuration: aeb
defaults:
  - override /planner: aeb
