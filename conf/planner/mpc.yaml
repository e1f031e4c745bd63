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
crash_cost: 1.0e6    # per step at and after a collision (true-simulator rollouts only)
warm_start: false    # give the optimizer the previous plan shifted by one step
