# A PPO peer (stable-baselines3): pipeline/config.py:PeerConfig holds every key, with units.
defaults:
  - /planner/cost@cost: ttc   # the planner's TTC cost, for reward=ttc
  - _self_

algorithm: ppo
env_steps: 100000
reward: sparse
n_envs: 4
policy:
  net_arch: [64, 64]
hyper:            # stable-baselines3's PPO arguments
  learning_rate: 3.0e-4
  n_steps: 256    # per env: 1,024 transitions per update with 4 envs
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
