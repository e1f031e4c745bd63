"""The planners' terminal cost (`planner.terminal_value`): the learned value of the state a
candidate plan (with its tail) ends in, added to the plan's cost.

    cost(plan) += discount^H' x weight x (V(s_H') + spread x sigma(s_H'))   (P, B) per particle, before the particles are aggregated

where H' is the plan's length with its tail, discount the objective's, V the published value
(`pipeline.value.model`) of the predicted end state's features (`pipeline.value.features`: the
end state's vehicles, the wheel after the last command, the road's edges) and sigma the spread
of V over the value's ensemble members: with `spread` > 0 an end state the members disagree on
costs more (pessimism where the value has seen little). Built from the planner's
`terminal_value` node: `artifact` (the value's folder, written by `train_value`), `weight` and
`spread`; the node is null when the planner has no terminal value.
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
    """`weight` x (the value in `artifact` + `spread` x its members' spread) of a rollout's
    last predicted state."""

    def __init__(self, artifact: str, weight: NonNegativeFloat = 1.0, spread: NonNegativeFloat = 0.0):
        self.artifact, self.weight, self.spread = artifact, weight, spread
        self.model = load_value(artifact)

    def __call__(self, p: Predicted) -> np.ndarray:
        """(P, B) the (pessimistic) value of each particle's end state (unweighted, undiscounted)."""
        end = p.states[:, :, -1]  # (P, B, V, 6)
        wheel = p.controls[:, -1, STEERING]  # (B,)
        features = value_features(end, wheel[None, :], p.scene.edges_y, self.model.vehicles)
        value, sigma = self.model.predict(features)
        return value + self.spread * sigma
