# Random shooting on the learned predictors (the paper's planner).
defaults:
  - optimizer: random_shooting
  - cost: ttc
  - _self_

name: mpc
_target_: pipeline.planning.agents.MPCAgent
dynamics:
  _target_: pipeline.planning.dynamics.LearnedDynamics
discount: 0.99       # per step, applied once by the agent
tail_steps: 0        # [steps] keep/keep after the plan, scored too (0: the paper)
crash_cost: 1.0e6    # per step at and after a collision (true-simulator rollouts; predicted ones with crash_check)
crash_check: false   # a collision in the predicted states (overlap, road edge) is a crash too (pipeline/planning/collision.py)
intent_probability: 0.0   # > 0: a car alongside in the next lane may come over (pipeline/planning/intents.py); 0: the paper
intent_duration_s: 2.0    # [s] the hypothesised lane change's duration
intent_range_m: 15.0      # [m] along the road from the CAV, the drivers considered
intent_when: always       # always | boxed: only when the CAV has no free lane beside it
envelope_cost: 0.0        # per step per m/s^2 the commands ask beyond envelope_margin * mu * g (pipeline/planning/envelope.py); 0: the paper
envelope_margin: 1.0      # [-] share of the friction circle the commands may use
warm_start: false    # give the optimizer the previous plan shifted by one step
particles: 1         # futures per candidate (a deterministic predictor has one whatever is asked)
propagation: expectation   # expectation | ts1 | tsinf (PETS trajectory sampling, for ensembles)
risk: mean           # aggregation over particles: mean | max | cvar
risk_alpha: 0.1      # cvar: the share of costliest particles averaged
