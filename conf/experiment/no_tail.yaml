# @package _global_
# The default planner (escape) without the keep/keep tail scored after the plan.
defaults:
  - override /planner: escape

planner:
  cost:
    tail_steps: 0
