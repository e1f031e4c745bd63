# A DQN peer (stable-baselines3): pipeline/config.py:PeerConfig holds every key, with units.
defaults:
  - /planner/cost@cost: ttc   # the planner's TTC cost, for reward=ttc
  - _self_

algorithm: dqn
env_steps: 100000
reward: sparse
n_envs: 4
policy:
  net_arch: [64, 64]
hyper:            # stable-baselines3's DQN arguments
  learning_rate: 5.0e-4
  buffer_size: 100000
  learning_starts: 1000     # [transitions] random actions before the first update
  batch_size: 64
  gamma: 0.99
  train_freq: 1             # one update per vector step (4 transitions with 4 envs)
  gradient_steps: 1
  target_update_interval: 1000
  exploration_fraction: 0.3 # share of the budget over which epsilon falls to its final value
  exploration_final_eps: 0.05
