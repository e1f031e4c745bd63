# Automatic emergency braking (pipeline/planning/human_reference.py): no reaction delay, 0.85 g
# with a jerk-limited build-up, below a TTC threshold to a vehicle ahead.
defaults:
  - cost: ttc
  - _self_

name: aeb
_target_: pipeline.planning.human_reference.AEBAgent
ttc_threshold_s: 1.5   # [s]
max_decel_g: 0.85
jerk_mps3: 25.0        # [m/s^3] an assumed AEB build-up (0.85 g in ~0.33 s)
