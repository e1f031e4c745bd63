# @package _global_
# The default planner on exact models once an error shows (planner/dynamics=known, reactive): a diagnostic.
defaults:
  - override /planner/dynamics: known

planner:
  dynamics:
    reactive: true
