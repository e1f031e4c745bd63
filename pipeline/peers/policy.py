"""`planner=sb3`: drive the CAV with a saved model-free policy, through the planners' interface.

plan_eval builds it like any planner (`conf/planner/sb3.yaml`), so its episodes, metrics, MLflow
runs and reports are the MPC planners'. Each step the env's observation goes through the same
fixed-size view the policy was trained on (`pipeline.peers.view`, with the env's road edges),
and the policy's greedy action is taken (PPO: the most probable action; DQN, QR-DQN: the
highest value; no exploration).
"""

from __future__ import annotations

import numpy as np

from pipeline.peers.artifact import load_policy
from pipeline.planning.agents import TimedPolicy


class SB3Policy(TimedPolicy):
    """`policy`: a folder published by `train_peer` (`peer.artifact`)."""

    def __init__(self, policy: str):
        super().__init__()
        self.network, self.view, self.manifest = load_policy(policy)

    def _act(self, env, obs) -> int:
        x = self.view(obs, env.road_edges_y)
        action, _ = self.network.predict(x[None], deterministic=True)
        return int(np.asarray(action).reshape(-1)[0])
