# @package _global_
# The default planner with the HDVs' true futures (planner/dynamics=known_hdv): a diagnostic.
defaults:
  - override /planner/dynamics: known_hdv
