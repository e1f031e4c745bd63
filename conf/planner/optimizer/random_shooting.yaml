# The paper's optimizer: n uniformly random action sequences, keep the cheapest.
_target_: pipeline.planning.optimizers.RandomShooting
n: ${n}                      # sequences sampled per decision
horizon: ${h}                # [steps of 0.05 s]
constant_candidates: false   # also score the 9 hold-one-action sequences
