# @package _global_
# The paper's method over its grid: speed 15/20/25 x n 5/10/20/30 x h 1/3/5/7/10, 20 episodes a cell.
defaults:
  - paper

hydra:
  sweeper:
    params:
      speed: 15,20,25
      n: 5,10,20,30
      h: 1,3,5,7,10
