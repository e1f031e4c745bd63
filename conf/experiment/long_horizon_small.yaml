# @package _global_
# long_horizon with 4 random sequences beside the 9 hold-one-action sequences.
defaults:
  - long_horizon

n: 4
