# @package _global_
# paper_env with 10 random sequences instead of 30.
defaults:
  - paper_env

n: 10
