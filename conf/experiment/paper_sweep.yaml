# @package _global_
# The paper's grid: speed 15/20/25 x n 5/10/20/30 x h 1/3/5/7/10, 20 episodes per cell.
#   python -m stages.plan_eval -m +experiment=paper_sweep
episodes: 20

hydra:
  sweeper:
    params:
      speed: 15,20,25
      n: 5,10,20,30
      h: 1,3,5,7,10
