"""Model-free peers: stable-baselines3 agents trained on `CrashImminent-v0` and driven through
the same `reset`/`act` interface as the planners.

- `view`: the fixed-size observation they see (the env's variable-length stack of rows, padded).
- `envs`: the training environments (the view, the reward variant, seeded episodes).
- `algorithms`: the algorithms a peer can be (PPO, DQN, QR-DQN) and their checked arguments.
- `artifact`: a trained policy as weights plus a manifest, published as one folder, loaded
  without unpickling anything.
- `policy`: `SB3Policy`, the planner that drives with a saved policy (`planner=sb3`).
- `training`: the training run of `stages.train_peer`.

Importing this package imports neither torch nor stable-baselines3.
"""
