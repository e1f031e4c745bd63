"""The planners' terminal cost (`planner.terminal_value`): the learned value of the state a
candidate plan (with its tail) ends in, added to the plan's cost.

    cost(plan) += discount^H' x weight x V(s_H')        (P, B) per particle, before the particles are aggregated

where H' is the plan's length with its tail, discount the objective's, and V the published
value (`pipeline.value.model`) of the predicted end state's features (`pipeline.value.features`:
the end state's vehicles, the wheel after the last command, the road's edges). Built from the
planner's `terminal_value` node: `artifact` (the value's folder, written by `train_value`) and
`weight`; the node is null when the planner has no terminal value.
"""

from __future__ import annotations

import numpy as np

from pipeline.checks import NonNegativeFloat, checked
from pipeline.planning.objective import Predicted
from pipeline.sim.features import CONTROL_FEATURES
from pipeline.value.features import value_features
from pipeline.value.model import load_value

STEERING = CONTROL_FEATURES.index("steering")


@checked
class TerminalValue:
    """`weight` x the value in `artifact` of a rollout's last predicted state."""

    def __init__(self, artifact: str, weight: NonNegativeFloat = 1.0):
        self.artifact, self.weight = artifact, weight
        self.model = load_value(artifact)

    def __call__(self, p: Predicted) -> np.ndarray:
        """(P, B) the value of each particle's end state (unweighted, undiscounted)."""
        end = p.states[:, :, -1]  # (P, B, V, 6)
        wheel = p.controls[:, -1, STEERING]  # (B,)
        features = value_features(end, wheel[None, :], p.scene.edges_y, self.model.vehicles)
        return self.model.predict(features)[0]
