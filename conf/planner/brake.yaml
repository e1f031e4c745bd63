# Baseline: automatic emergency braking below a TTC threshold to a vehicle ahead.
defaults:
  - cost: ttc
  - _self_

name: brake
_target_: pipeline.planning.agents.BrakeAgent
ttc_threshold_s: 1.5   # [s] full brake below this TTC to a vehicle ahead
