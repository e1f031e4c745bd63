# @package _global_
# Beyond the paper, for friction-limited physics: a car whose front wheels turn at 0.4 rad/s
# needs about a second to swerve and as long to straighten up, so the paper's h=3 (0.15 s) cannot
# see that its escape runs off the road (most h=3 failures are road-edge crashes). Plan 10 steps,
# score each plan 10 more steps of keep/keep, and also score the 9 hold-one-action sequences.
#   python -m stages.plan_eval +experiment=long_horizon [speed=25]
h: 10
planner:
  tail_steps: 10
  optimizer:
    constant_candidates: true
