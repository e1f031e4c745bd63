# @package _global_
# The default planner (escape) without charging a predicted collision as a crash.
defaults:
  - override /planner: escape

planner:
  cost:
    terms:
      crash:
        predicted: false
