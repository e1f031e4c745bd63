# @package _global_
# The default planner (escape) without the stable handling envelope.
defaults:
  - override /planner: escape

planner:
  cost:
    terms:
      envelope:
        weight: 0.0
