# @package _global_
# paper_search with the stable handling envelope term.
defaults:
  - paper_search
  - /planner/cost/terms@planner.cost.terms.envelope: envelope
