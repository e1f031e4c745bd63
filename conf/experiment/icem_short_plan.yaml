# @package _global_
# short_plan searched with iCEM (pipeline/planning/icem.py): 10 samples from the per-step
# distributions warm-started from the previous decision, beside the shifted previous plan, the
# kept elite and the mode; one iteration a decision (the refinement runs across decisions); no
# hold-one-action sequences (they would cost 9 of about 13 sequences). About 192 model
# evaluations a decision, under a third of short_plan's random shooting at n=30 (624).
# Measured (session 12, README "On the hard preset"; hard, 25 m/s, round-1 fcn, both envelope
# keys, 900 fresh episodes): 84.2% against short_plan's 83.4% (McNemar p = 0.53); on 600 of them
# 84.8% against long_horizon's 77.2% (p = 2e-6) and random shooting at its budget (n=4 + the 9,
# 208 evaluations) 80.0% (p = 0.004).
#   python -m stages.plan_eval +experiment=icem_short_plan [speed=25]
defaults:
  - short_plan
  - override /planner: icem
n: 10
planner:
  optimizer:
    iterations: 1
    constant_candidates: false
