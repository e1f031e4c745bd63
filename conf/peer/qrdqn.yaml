# A QR-DQN peer (sb3-contrib): DQN's settings with a distributional head of n_quantiles.
defaults:
  - /planner/cost@cost: ttc   # the planner's TTC cost, for reward=ttc
  - _self_

algorithm: qrdqn
env_steps: 100000
reward: sparse
n_envs: 4
policy:
  net_arch: [64, 64]
  n_quantiles: 50
hyper:            # sb3-contrib's QRDQN arguments
  learning_rate: 5.0e-4
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 64
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  target_update_interval: 1000
  exploration_fraction: 0.3
  exploration_final_eps: 0.05
