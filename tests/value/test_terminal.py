"""The planners' terminal cost: weight x the value of each plan's end state, discounted to the
end of the rollout, added before the particles are aggregated."""

import numpy as np
import pytest
import torch

from pipeline import components
from pipeline.planning.dynamics import Rollout, Scene
from pipeline.value.features import value_features
from pipeline.value.model import ValueModel, save_value
from pipeline.value.terminal import TerminalValue
from tests.planning.helpers import H, env_after, learned, ttc_objective

COST = ttc_objective()  # its own: a test elsewhere replaces the shared objective's `of` on its instance


@pytest.fixture
def value_dir(tmp_path):
    torch.manual_seed(0)
    model = ValueModel(vehicles=6, hidden=8, members=2, crash_cost=1e3, discount=0.98)
    return save_value(model, tmp_path / "value")


def test_the_terminal_cost_is_the_discounted_weighted_value_of_each_end_state(value_dir):
    env, hist = env_after(3)
    dyn = learned(env)
    terminal = TerminalValue(str(value_dir), weight=2.5)
    scene = Scene.observe(env, hist.array())
    dyn.prepare(scene)
    actions = np.random.default_rng(1).integers(9, size=(7, H))
    with_value = COST.of(dyn, scene, terminal)(actions)
    without = COST.of(dyn, scene)(actions)
    out = dyn.rollout(actions)
    wheel = out.controls[:, -1, 1]
    v = terminal.model.predict(value_features(out.states[0, :, -1], wheel, scene.edges_y, 6))[0]
    np.testing.assert_allclose(with_value - without, COST.discount ** H * 2.5 * v, rtol=1e-9)
    assert np.ptp(v) > 0  # the end states differ, so do their values


def test_spread_adds_the_members_disagreement_on_each_end_state(value_dir):
    env, hist = env_after(3)
    dyn = learned(env)
    scene = Scene.observe(env, hist.array())
    dyn.prepare(scene)
    actions = np.random.default_rng(2).integers(9, size=(7, H))
    plain, pessimistic = TerminalValue(str(value_dir), weight=2.0), TerminalValue(str(value_dir), weight=2.0, spread=3.0)
    out = dyn.rollout(actions)
    _, sigma = plain.model.predict(value_features(out.states[0, :, -1], out.controls[:, -1, 1], scene.edges_y, 6))
    diff = COST.of(dyn, scene, pessimistic)(actions) - COST.of(dyn, scene, plain)(actions)
    np.testing.assert_allclose(diff, COST.discount ** H * 2.0 * 3.0 * sigma, rtol=1e-9)
    assert sigma.min() > 0  # two members that disagree


def test_an_end_state_after_a_true_crash_adds_nothing(value_dir):
    class Crashed:
        def rollout(self, actions):
            states = np.zeros((1, len(actions), actions.shape[1], 2, 6))
            states[..., 1, 0] = 30.0
            valid = np.ones(states.shape[:3], dtype=bool)
            valid[:, 0, -1] = False
            return Rollout(states, crashed=~valid, valid=valid)

    env, hist = env_after(1)
    scene = Scene.observe(env, hist.array())
    actions = np.full((2, H), 4)
    terminal = TerminalValue(str(value_dir), weight=1.0)
    diff = COST.of(Crashed(), scene, terminal)(actions) - COST.of(Crashed(), scene)(actions)
    assert diff[0] == 0.0 and diff[1] > 0.0


def test_the_node_is_checked_like_every_component(value_dir):
    node = {"_target_": "pipeline.value.terminal.TerminalValue", "artifact": str(value_dir), "weight": -1.0}
    with pytest.raises(Exception, match="planner.terminal_value.weight: must be >= 0"):
        components.check(node, "planner.terminal_value")
    with pytest.raises(Exception, match="planner.terminal_value.spread: must be >= 0"):
        components.check({**node, "weight": 1.0, "spread": -0.5}, "planner.terminal_value")
    with pytest.raises(Exception, match="did you mean `planner.terminal_value.weight`"):
        components.check({**node, "weight": 1.0, "wieght": 1.0}, "planner.terminal_value")


def test_the_mpc_agent_scores_its_plans_with_its_terminal_value(value_dir):
    from pipeline.planning.agents import MPCAgent
    from tests.planning.helpers import Fixed

    env, _ = env_after(0)
    obs = env.state_matrix()
    seen = []

    class Spy:
        def of(self, dynamics, scene, **terminal):
            seen.append(terminal)
            return COST.of(dynamics, scene, **terminal)

    terminal = TerminalValue(str(value_dir), weight=1.0)
    for value in (None, terminal):
        agent = MPCAgent(learned(env), Fixed(np.full(H, 4)), Spy(), window=5, terminal_value=value)
        agent.reset(env, obs)
        assert agent.act(env, obs) == 4
    assert seen == [{}, {"terminal": terminal}]
