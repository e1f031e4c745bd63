# @package _global_
# The policies of +experiment=peer_budgets driven by plan_eval (planner=sb3) on fresh episodes:
# seed=1's episode seeds (10,000,000 + k), which no training (5,000,000 + i per training seed
# block) or warm-up episode uses; docs/peers.md.
#   python -m stages.plan_eval -m hydra/launcher=basic +experiment=peer_eval peer=ppo,dqn peer.reward=sparse,ttc
#   python -m stages.plan_eval +experiment=peer_eval peer=ppo peer.env_steps=1000000 peer.seed=0
# The hard preset: +experiment=[peer_eval,hard].
defaults:
  - override /planner: sb3

speed: 25
seed: 1
episodes: 300
paths:
  experience_dir: ${paths.data_dir}/peer-experience   # kept apart from the experience retrain merges

hydra:
  sweeper:
    params:
      peer.env_steps: 10000,100000
      peer.seed: 0,1,2
