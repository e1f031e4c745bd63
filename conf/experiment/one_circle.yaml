# @package _global_
# The default planner (escape) with one circle per car in the TTC terms, as the authors' cost.
defaults:
  - override /planner: escape

planner:
  cost:
    terms:
      ttc:
        circles: 1
