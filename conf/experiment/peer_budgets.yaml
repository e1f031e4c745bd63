# @package _global_
# Success against experience: a model-free peer trained for 1e4 and 1e5 env steps, three training
# seeds each, at 25 m/s (the target's speed); docs/peers.md. The 1e6 budget has one seed, run apart:
#   python -m stages.train_peer -m hydra/launcher=basic +experiment=peer_budgets peer=ppo,dqn peer.reward=sparse,ttc
#   python -m stages.train_peer +experiment=peer_budgets peer=ppo peer.env_steps=1000000
# The hard preset: +experiment=[peer_budgets,hard]. Evaluate them with +experiment=peer_eval.
speed: 25

hydra:
  sweeper:
    params:
      peer.env_steps: 10000,100000
      seed: 0,1,2
