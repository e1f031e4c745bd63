# Baseline: automatic emergency braking below a TTC threshold to a vehicle ahead.
name: brake
kind: brake
brake_ttc_s: 1.5
