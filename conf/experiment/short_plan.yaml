# @package _global_
# long_horizon's look-ahead with fewer free steps: plan 4 steps (0.2 s), score each plan 12 more
# steps of keep/keep (0.6 s), and also score the 9 hold-one-action sequences. The tail shows the
# road edge as long_horizon's does, and 9^4 sequences are few enough for a small search to cover.
# Measured (session 12, README "On the hard preset"): hard preset, 25 m/s, the round-1 fcn pair,
# n=30, planner.crash_check=true planner.envelope_cost=100, 600 fresh episodes: 84.7% against
# long_horizon's 77.2% (McNemar p = 2e-6) at 624 evaluations a decision against 780, p99 5.6 ms
# (83.4% over 900).
#   python -m stages.plan_eval +experiment=short_plan [speed=25]
h: 4
planner:
  tail_steps: 12
  optimizer:
    constant_candidates: true
