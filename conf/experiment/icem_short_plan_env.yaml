# @package _global_
# icem_short_plan with crash_check and the stable handling envelope term.
defaults:
  - icem_short_plan
  - crash_check
  - /planner/cost/terms@planner.cost.terms.envelope: envelope
