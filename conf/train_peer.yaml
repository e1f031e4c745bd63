# train_peer: a model-free peer (stable-baselines3) trained on the scenario, its policy published.
defaults:
  - config
  - _self_

stage: train_peer

hydra:
  help:
    app_name: train_peer
    header: |
      Train a model-free peer (stable-baselines3 PPO or DQN, sb3-contrib QR-DQN) on the
      scenario at `speed`, on training seeds no evaluation uses; log its learning curve to MLflow
      and publish its policy (weights + manifest) to peer.artifact.

      Main keys:
        peer=ppo|dqn|qrdqn          the algorithm (conf/peer/<name>.yaml; peer.hyper.* its arguments)
        peer.env_steps=100000       the budget [env steps]
        peer.reward=sparse|ttc      the env's reward (-1 at a crash), or also the planner's TTC cost
        peer.vehicles=6             HDV rows of the fixed-size view
        speed=25 seed=0             the scenario's speed; the training seed
        +experiment=hard            the hard preset (its policies live under outputs/models/hard/)
        -m +experiment=peer_budgets peer=ppo,dqn   the budgets-and-seeds sweep

      Then: python -m stages.plan_eval planner=sb3 peer=<same keys> seed=1   (fresh episodes)

      Usage: python -m stages.train_peer [key=value ...]
      Hydra's own options: --hydra-help; the composed config: --cfg job [--resolve]
