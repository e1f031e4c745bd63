# @package _global_
# short_plan searched with iCEM (pipeline/planning/icem.py): 2 samples an iteration beside the 9
# hold-one-action sequences, the shifted previous plan and the kept elite, 2 iterations: about a
# third of short_plan's random-shooting evaluations at n=30 (README "On the hard preset").
#   python -m stages.plan_eval +experiment=icem_short_plan [speed=25]
defaults:
  - short_plan
  - override /planner: icem
n: 2
planner:
  optimizer:
    iterations: 2
