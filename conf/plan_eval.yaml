# plan_eval: drive the CAV with the configured planner (Algorithm 1, #3) and score it.
defaults:
  - config
  - _self_

stage: plan_eval
episodes: 20    # the paper's 20 episodes per setting
