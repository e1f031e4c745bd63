# @package _global_
# short_plan with crash_check and the stable handling envelope term.
defaults:
  - short_plan
  - crash_check
  - /planner/cost/terms@planner.cost.terms.envelope: envelope
