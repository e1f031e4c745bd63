# @package _global_
# short_plan searched with iCEM (pipeline/planning/icem.py): 2 samples an iteration beside the 9
# hold-one-action sequences, the shifted previous plan and the kept elite, 2 iterations: about a
# third of short_plan's random-shooting evaluations at n=30 (221 against 624). Measured (session
# 12, README "On the hard preset"; hard, 25 m/s, round-1 fcn, both envelope keys, 600 fresh
# episodes): 82.7%, against short_plan's 84.7% (p = 0.19) and long_horizon's 77.2% (p = 0.001).
#   python -m stages.plan_eval +experiment=icem_short_plan [speed=25]
defaults:
  - short_plan
  - override /planner: icem
n: 2
planner:
  optimizer:
    iterations: 2
