# @package _global_
# long_horizon over 5 trajectory-sampled futures, scored by the CVaR of the costliest 40%.
defaults:
  - long_horizon

planner:
  dynamics:
    particles: 5
    propagation: ts1
  cost:
    risk: cvar
    risk_alpha: 0.4
