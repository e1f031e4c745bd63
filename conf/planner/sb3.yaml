# A model-free peer's saved policy (stages.train_peer), driven through the planner interface.
# Which one: the `peer` keys that named it when it was trained, e.g.
#   python -m stages.plan_eval planner=sb3 peer=dqn peer.env_steps=10000 peer.seed=2 speed=25 seed=1
# or planner.policy=<folder> directly.
name: sb3
_target_: pipeline.peers.policy.SB3Policy
policy: ${peer.artifact}
