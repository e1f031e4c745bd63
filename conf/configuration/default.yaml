# @package _global_
# plan_eval's own default composition, nothing overridden: whatever the default planner is.
#   python -m stages.plan_eval +configuration=default
configuration: default
