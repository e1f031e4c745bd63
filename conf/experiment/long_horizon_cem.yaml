# @package _global_
# long_horizon searched with the cross-entropy method.
defaults:
  - long_horizon
  - override /planner: cem
