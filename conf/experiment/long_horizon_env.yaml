# @package _global_
# long_horizon with crash_check and the stable handling envelope term.
defaults:
  - long_horizon
  - crash_check
  - /planner/cost/terms@planner.cost.terms.envelope: envelope
