# @package _global_
# short_plan_env with 4 random sequences beside the 9 hold-one-action sequences.
defaults:
  - short_plan_env

n: 4
