"""The MPC agent: a few parts (dynamics, optimizer, objective, window), replanning every step."""

import inspect

import numpy as np
import pytest

from pipeline.planning import agents, baselines, human_reference
from pipeline.planning.agents import TimedPolicy
from pipeline.planning.dynamics import TrueDynamics
from pipeline.planning.optimizers import constant_sequences
from pipeline.sim.actions import KEEP, LEFT, RIGHT, decompose
from tests.planning.helpers import H, Fixed, env_after, learned, mpc, objective, rs


def test_agent_executes_the_first_action_of_the_plan_and_replans_every_step():
    env, _ = env_after(0)
    obs = env.state_matrix()
    opt = Fixed([2, 7, 0, 5])
    agent = mpc(learned(env), opt)
    agent.reset(env, obs)
    for k in range(3):
        assert agent.act(env, obs) == 2
        obs, *_ = env.step(2)
        assert opt.calls == k + 1


def test_agent_reset_does_not_count_the_first_observation_twice():
    # an agent reset on a state with the wheel turned and the brake on (e.g. mid-episode):
    # the first decision sees the padded window, whose only nonzero past command is the one
    # in the reset observation (the previous action's, C[t-1]), not that observation twice
    env, _ = env_after(3, actions=[2, 2, 0])
    obs = env.state_matrix()
    assert obs[0, 7] != 0 and obs[0, 8] != 0
    dyn = learned(env)
    agent = mpc(dyn, Fixed([4, 4]))
    agent.reset(env, obs)
    agent.act(env, obs)
    np.testing.assert_array_equal(dyn.past_controls[:-1], 0.0)
    np.testing.assert_array_equal(dyn.past_controls[-1], obs[0, 6:9])
    np.testing.assert_array_equal(dyn.cav_states, np.repeat(obs[None, 0, :6], 5, axis=0))
    assert dyn.wheel == obs[0, 7]
    obs1, *_ = env.step(4)
    agent.act(env, obs1)
    np.testing.assert_array_equal(dyn.past_controls[:-2], 0.0)
    np.testing.assert_array_equal(dyn.past_controls[-2:], np.stack([obs[0, 6:9], obs1[0, 6:9]]))
    np.testing.assert_array_equal(dyn.cav_states[-2:], np.stack([obs[0, :6], obs1[0, :6]]))
    np.testing.assert_array_equal(dyn.cav_states[:-1], np.repeat(obs[None, 0, :6], 4, axis=0))


def test_agent_decisions_are_timed():
    env, hist = env_after(0)
    obs = env.state_matrix()
    agent = mpc(learned(env), rs(5, H, np.random.default_rng(0)))
    agent.reset(env, obs)
    for _ in range(3):
        a = agent.act(env, obs)
        assert 0 <= a < 9 and isinstance(a, int)
        obs, *_ = env.step(a)
    assert len(agent.decision_ms) == 3 and all(0 < ms < 10_000 for ms in agent.decision_ms)


@pytest.mark.parametrize("seed", [0, 3])
def test_mpc_on_true_dynamics_swerves_away_from_the_at_fault(seed, monkeypatch):
    """side_left: the at-fault car comes from the left (low y). After 12 keep steps, keep/keep
    and every left-steering constant sequence crash within the horizon; the planner must steer
    right (away), and the plan it picked does not crash."""
    env, hist = env_after(12, seed=seed, scripted=True)
    obs = env.state_matrix()
    assert obs[1, 1] < obs[0, 1]  # at-fault on the CAV's left, closing laterally
    assert obs[1, 3] > 0
    const = objective(env, None, TrueDynamics())(constant_sequences(10))
    assert const[KEEP] >= 1e6 and all(const[3 * lon + LEFT] >= 1e6 for lon in range(3))

    scored = []
    agent = mpc(TrueDynamics(), rs(10, 10, np.random.default_rng(0), constant_candidates=True))
    of = agent.cost.of

    def spy(dynamics, scene):
        cost_of = of(dynamics, scene)

        def recorded(actions):
            costs = cost_of(actions)
            scored.append((actions, costs))
            return costs

        return recorded

    monkeypatch.setattr(agent.cost, "of", spy)  # the objective is shared by other tests: restored after this one
    agent.reset(env, obs)
    action = agent.act(env, obs)
    lon, lat = decompose(action)
    assert lat == RIGHT
    ((actions, costs),) = scored
    assert costs.min() < 1e6
    assert action == actions[int(np.argmin(costs))][0]
    # executing the chosen action and then keeping right does not crash now
    _, _, terminated, _, info = env.step(action)
    assert not terminated




def test_the_agent_records_each_decisions_model_evaluations():
    env, _ = env_after(0)
    obs = env.state_matrix()
    agent = mpc(learned(env), rs(5, H, np.random.default_rng(0), constant_candidates=True))
    agent.reset(env, obs)
    agent.act(env, obs)
    assert agent.model_evaluations == [(5 + 9) * H]


def test_the_agent_resets_its_optimizer_per_episode_and_passes_no_initial_guess():
    env, _ = env_after(0)
    obs = env.state_matrix()

    class Spy(Fixed):
        resets, x0s = 0, []

        def reset(self):
            self.resets += 1

        def optimize(self, obj_fun, x0=None):
            self.x0s.append(x0)
            return super().optimize(obj_fun, x0)

    spy = Spy([1, 2, 3, 5])
    agent = mpc(learned(env), spy)
    for _ in range(2):
        agent.reset(env, obs)
        agent.act(env, obs)
        agent.act(env, obs)
    assert spy.resets == 2 and spy.x0s == [None] * 4


POLICIES = [
    cls
    for module in (agents, baselines, human_reference)
    for cls in vars(module).values()
    if inspect.isclass(cls) and issubclass(cls, TimedPolicy) and cls.__module__ == module.__name__ and cls is not TimedPolicy
]


@pytest.mark.parametrize("cls", POLICIES, ids=lambda c: c.__name__)
def test_no_policy_takes_more_than_eight_arguments(cls):
    params = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
    assert len(params) <= 8, params


def test_a_non_finite_cost_is_refused_naming_the_predictor():
    """A broken model (NaN weights) gives NaN futures, whose TTC terms would all be 0 (a planner
    blind to every HDV) or NaN (an index error deep in the optimizer): the agent refuses the
    decision with a message that points at the pair."""
    import torch

    from pipeline.errors import NonFiniteError

    from pipeline.planning.dynamics import LearnedDynamics
    from tests.planning.helpers import fresh_pair

    env, _ = env_after(2)
    f_cav, f_hdv = fresh_pair()
    with torch.no_grad():
        for tensor in f_hdv.state_dict().values():  # weights and normalisation alike
            if tensor.is_floating_point():
                tensor.fill_(float("nan"))
    agent = mpc(LearnedDynamics(f_cav, f_hdv, env.scenario, np.random.default_rng(0)), rs(10, H, np.random.default_rng(0)))
    obs = env.state_matrix()
    agent.reset(env, obs)
    with pytest.raises(NonFiniteError, match=r"predicted states are not finite.*predictor\.artifact"):
        agent.act(env, obs)
    # a cost that is not finite on finite states (a broken term or terminal value) is refused too
    from pipeline.planning.objective import finite_costs

    with pytest.raises(NonFiniteError, match=r"2 of 3 candidate plans"):
        finite_costs(np.array([0.0, np.nan, np.inf]))
