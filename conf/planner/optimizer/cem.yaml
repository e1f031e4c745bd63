# Cross-entropy method on per-step categorical distributions, refitted to the best n // 3.
_target_: pipeline.planning.optimizers.CEM
n: ${n}                      # sequences sampled per iteration
horizon: ${h}                # [steps of 0.05 s]
iterations: 3
alpha: 0.1                   # weight kept on the previous distribution when refitting
constant_candidates: false   # also score the 9 hold-one-action sequences (first iteration)
