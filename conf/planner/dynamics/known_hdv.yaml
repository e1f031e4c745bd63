# The CAV on the learned f_CAV, the HDVs on their true futures (a diagnostic).
# The HDVs' futures read off a copy of the simulator in which the CAV keeps on and touches nothing:
# the mirror of known_ego, for the HDV predictor's share of the learned planner's gap to the oracle.
_target_: pipeline.planning.dynamics.KnownHdvDynamics
reactive: false   # true: the true futures only while an error is visible (f_HDV's before): no foresight
known_roles: null  # null: every HDV; e.g. [at_fault]: the true futures of these roles only, f_HDV's for the others
