# The CAV on its exact vehicle model, the HDVs on their true futures (a diagnostic).
# known_ego and known_hdv at once: what is left to the oracle is the HDVs' reactions to the plan,
# and with reactive, what is left to the calibration's reactive search is the planner's own search and cost.
_target_: pipeline.planning.dynamics.KnownDynamics
reactive: false   # true: the HDVs' true futures only while an error is visible (f_HDV's before)
known_roles: null  # null: every HDV; e.g. [at_fault]: the true futures of these roles only, f_HDV's for the others
