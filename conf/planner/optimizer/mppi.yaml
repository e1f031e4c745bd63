# MPPI for discrete actions (pipeline/planning/mppi.py): softmax-weighted categorical updates,
# temporally correlated sampling, warm-started from the previous decision.
_target_: pipeline.planning.mppi.MPPI
n: ${n}                    # sequences per iteration
horizon: ${h}              # [steps of 0.05 s]
iterations: 2
temperature: 0.5           # in units of the batch's cost standard deviation
correlation: 0.0           # a step repeats the previous action with this probability (0.8: -21 points, README)
alpha: 0.1                 # weight kept on the previous distribution
constant_candidates: false
