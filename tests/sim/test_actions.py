import numpy as np
import pytest

from pipeline.sim.actions import ControlState, action_controls, apply_action, decompose
from pipeline.sim.config import ScenarioConfig

CFG = ScenarioConfig(throttle_level=0.6, brake_level=1.0, steering_step=0.1)


def test_action_layout():
    assert decompose(4) == (1, 1)  # keep/keep
    assert decompose(0) == (0, 0)  # brake/left
    assert decompose(8) == (2, 2)  # gas/right


def test_pedals_are_exclusive_and_set_by_levels():
    s = ControlState()
    assert apply_action(s, 7, CFG).as_tuple() == (0.6, 0.0, 0.0)  # gas
    assert apply_action(s, 1, CFG).as_tuple() == (0.0, 0.0, 1.0)  # brake
    assert apply_action(ControlState(throttle=0.6), 4, CFG).as_tuple() == (0.0, 0.0, 0.0)  # keep releases


def test_wheel_persists_moves_by_step_and_saturates():
    s = ControlState()
    for _ in range(3):
        s = apply_action(s, 5, CFG)  # keep/right
    assert s.steering == pytest.approx(0.3)
    s = apply_action(s, 4, CFG)
    assert s.steering == pytest.approx(0.3)  # persists
    for _ in range(30):
        s = apply_action(s, 3, CFG)  # keep/left
    assert s.steering == -1.0


def test_vectorised_logic_matches_the_scalar_one():
    rng = np.random.default_rng(0)
    actions = rng.integers(9, size=(16, 25))
    start = rng.uniform(-1, 1, size=16).round(1)
    batch = action_controls(actions, start, CFG)
    for b in range(16):
        s = ControlState(steering=float(start[b]))
        for t in range(25):
            s = apply_action(s, int(actions[b, t]), CFG)
            np.testing.assert_allclose(batch[b, t], s.as_tuple(), atol=1e-9)
