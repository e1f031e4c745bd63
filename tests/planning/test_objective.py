"""The objective (`planner.cost`): named cost terms over a rollout, weighted, discounted once,
the keep/keep tail, particles aggregated by the risk measure."""

import typing

import numpy as np
import pytest

from pipeline.checks import NonNegativeFloat
from pipeline.planning.dynamics import LearnedDynamics, Rollout, Scene, TrueDynamics
from pipeline.planning.objective import Objective, Predicted, aggregate
from pipeline.planning.optimizers import constant_sequences
from pipeline.planning.terms import Crash, EdgeTTC, Envelope, VehicleTTC
from pipeline.sim.actions import KEEP
from pipeline.predictors.ensemble import EnsemblePredictor
from tests.conftest import make_predictor
from tests.planning.helpers import COST, H, TTC, env_after, learned, objective, ttc_objective


def test_learned_objective_maps_b_h_to_b():
    env, hist = env_after(3)
    cost_of = objective(env, hist, learned(env))
    actions = np.random.default_rng(0).integers(9, size=(11, H))
    costs = cost_of(actions)
    assert costs.shape == (11,)
    assert np.all(np.isfinite(costs)) and np.all(costs >= 0)
    # batching changes nothing: each row alone costs the same
    one_by_one = np.array([cost_of(actions[i : i + 1])[0] for i in range(len(actions))])
    np.testing.assert_allclose(costs, one_by_one, rtol=1e-12)
    assert cost_of(constant_sequences(1)).shape == (9,)


def test_learned_objective_is_the_discounted_sum_of_step_costs():
    env, hist = env_after(2)
    dyn = learned(env)
    cost_of = objective(env, hist, dyn)
    captured = {}
    rollout = dyn.f_cav.rollout

    def spy(*args, **kwargs):
        captured["cav"] = out = rollout(*args, **kwargs)
        return out

    dyn.f_cav.rollout = spy
    actions = np.random.default_rng(3).integers(9, size=(5, H))
    costs = cost_of(actions)
    cav, hdv = captured["cav"], dyn.hdv_future(H)
    assert cav.shape == (5, H, 6) and hdv.shape == (1, 3, H, 6)  # one particle: deterministic
    hdv = hdv[0]
    for i in range(5):
        expect = sum(
            0.99**t * float(TTC(cav[i, t, 0:2], cav[i, t, 2:4], hdv[:, t, 0:2], hdv[:, t, 2:4], env.road_edges_y))
            for t in range(H)
        )
        assert costs[i] == pytest.approx(expect, rel=1e-10)


def test_tail_steps_extend_the_scored_horizon_with_keep():
    env, hist = env_after(3)
    dyn = learned(env)
    cost_of = objective(env, hist, dyn, ttc_objective(tail_steps=2))
    seen = []
    rollout = dyn.f_cav.rollout

    def spy(states, past, future, horizon=None, **kwargs):
        seen.append(future.copy())
        return rollout(states, past, future, horizon, **kwargs)

    dyn.f_cav.rollout = spy
    cost_of(np.full((2, H), 8))  # gas/right held: the wheel moves right every step
    (future,) = seen
    assert future.shape == (2, H + 2, 3)
    assert dyn.hdv_future(H + 2).shape == (1, 3, H + 2, 6)
    # the tail holds the wheel where the plan left it and releases the pedals
    np.testing.assert_allclose(future[:, H:, 1], future[:, H - 1 : H, 1].repeat(2, axis=1))
    np.testing.assert_array_equal(future[:, H:, 0], 0.0)
    np.testing.assert_array_equal(future[:, H:, 2], 0.0)


def test_the_cost_sees_any_number_of_hdvs():
    """States with 3 and with 11 HDVs score through the same function: the planner is not tied
    to the scenario's four vehicles."""
    rng = np.random.default_rng(0)
    for hdvs in (3, 11):
        states = rng.normal(size=(1, 4, H, 1 + hdvs, 6)) * [5.0, 2.0, 3.0, 1.0, 1.0, 1.0]
        assert TTC.of_states(states, (-2.0, 10.0)).shape == (1, 4, H)
    # adding a far, receding HDV changes nothing
    base = rng.normal(size=(1, 2, H, 4, 6))
    far = np.concatenate([base, np.broadcast_to([500.0, 4.0, 60.0, 0.0, 0.0, 0.0], (1, 2, H, 1, 6))], axis=3)
    np.testing.assert_allclose(TTC.of_states(far, (-2.0, 10.0)), TTC.of_states(base, (-2.0, 10.0)))


def test_risk_aggregates_particle_costs():
    costs = np.array([[1.0, 10.0], [2.0, 0.0], [3.0, 5.0], [10.0, 1.0]])  # (P=4, B=2)
    np.testing.assert_allclose(aggregate(costs, "mean", 0.1), [4.0, 4.0])
    np.testing.assert_allclose(aggregate(costs, "max", 0.1), [10.0, 10.0])
    np.testing.assert_allclose(aggregate(costs, "cvar", 0.5), [6.5, 7.5])  # the worst 2 of 4
    np.testing.assert_allclose(aggregate(costs, "cvar", 0.1), [10.0, 10.0])  # ceil(0.4) = 1: the max
    np.testing.assert_allclose(aggregate(costs, "cvar", 1.0), [4.0, 4.0])
    np.testing.assert_allclose(aggregate(costs[:1], "cvar", 0.5), costs[0])  # one particle: itself


def test_particles_of_a_stochastic_model_reach_the_risk_measure():
    """A stub backend with 3 particles whose costs differ: mean and max choose differently."""
    env, hist = env_after(3)

    class ThreeFutures:
        def prepare(self, scene):
            self.base = scene.history[-1, :, :6]

        def rollout(self, actions):
            particles = 3
            b, h = actions.shape
            states = np.broadcast_to(self.base, (particles, b, h, *self.base.shape)).copy()
            # candidate 0: safe in two particles, a near-miss in one; candidate 1: mildly risky in all
            states[2, 0, :, 1, 0:2] = states[2, 0, :, 0, 0:2] + [15.0, 0.0]
            states[2, 0, :, 1, 2:4] = states[2, 0, :, 0, 2:4] - [10.0, 0.0]
            states[:, 1, :, 1, 0:2] = states[:, 1, :, 0, 0:2] + [12.0, 0.0]
            states[:, 1, :, 1, 2:4] = states[:, 1, :, 0, 2:4] - [5.0, 0.0]
            mask = np.zeros((particles, b, h), dtype=bool)
            return Rollout(states, crashed=mask, valid=~mask)

    scene = Scene.observe(env, hist.array())
    dyn = ThreeFutures()
    dyn.prepare(scene)
    by_risk = {}
    for risk in ("mean", "max"):
        costs = ttc_objective(risk=risk).of(dyn, scene)(np.zeros((2, H), dtype=int))
        by_risk[risk] = costs
    assert int(np.argmin(by_risk["mean"])) == 0  # on average candidate 0 is safer ...
    assert int(np.argmin(by_risk["max"])) == 1  # ... but its worst particle is worse: max avoids it


def test_crash_check_charges_a_predicted_collision_as_a_crash():
    """A stub backend: candidate 0 drives into the vehicle ahead at step 2 of 4 (through it:
    the TTC cost sees the overlap for one step only), candidate 1 stays inside the follower's
    safety distance all along without touching it. By TTC alone the collision is cheaper; with
    the crash term's `predicted` it costs the crash weight per step from the collision on."""
    env, hist = env_after(3)

    class TwoFutures:
        def prepare(self, scene):
            self.base = scene.history[-1, :, :6].copy()

        def rollout(self, actions):
            b, h = actions.shape
            states = np.broadcast_to(self.base, (1, b, h, *self.base.shape)).copy()
            cav = states[0, :, :, 0, 0:2]
            states[0, :, :, 2:, 0:2] = cav[:, :, None] + [0.0, 50.0]  # the others far away
            states[0, :, :, 1, 0:2] = cav + [[[20.0, 0.0], [9.0, 0.0], [3.0, 0.0], [-6.0, 0.0]]][0]  # 0: ahead, hit at step 2, then through
            states[0, 1, :, 1, 0:2] = cav[1] + [-5.5, 0.0]  # 1: 0.5 m behind, all along
            states[0, :, :, 1:, 2:4] = states[0, :, :, :1, 2:4]  # every vehicle at the CAV's velocity
            mask = np.zeros((1, b, h), dtype=bool)
            return Rollout(states, crashed=mask, valid=~mask)

    scene = Scene.observe(env, hist.array())
    dyn = TwoFutures()
    dyn.prepare(scene)
    actions = np.full((2, H), KEEP)
    ttc_only = COST.of(dyn, scene)(actions)
    checked = ttc_objective(predicted=True).of(dyn, scene)(actions)
    assert ttc_only[0] < ttc_only[1]  # by TTC alone the collision looks cheaper
    assert checked[1] == pytest.approx(ttc_only[1])  # no collision: nothing added
    assert checked[0] == pytest.approx(ttc_only[0] + 1e6 * 2)  # steps 2 and 3 charged
    assert int(np.argmin(checked)) == 1




class Constant:
    """A stub backend: every vehicle holds its current state for the whole horizon."""

    def prepare(self, scene):
        self.base = scene.history[-1, :, :6].copy()

    def rollout(self, actions):
        b, h = actions.shape
        return Rollout.of(np.broadcast_to(self.base, (1, b, h, *self.base.shape)).copy())


class PerStep:
    """A term costing `values[k]` at step k, for every particle and plan."""

    def __init__(self, weight, values, discounted=True):
        self.weight, self.values, self.discounted = weight, np.asarray(values, float), discounted

    def __call__(self, p):
        assert isinstance(p, Predicted) and p.states.ndim == 5 and p.actions.shape == p.states.shape[1:3]
        return np.broadcast_to(self.values, p.states.shape[:3])


def test_terms_are_weighted_discounted_once_and_summed():
    env, hist = env_after(3)
    scene = Scene.observe(env, hist.array())
    dyn = Constant()
    dyn.prepare(scene)
    objective = ttc_objective(discount=0.5)
    objective.terms = {"a": PerStep(2.0, [1, 1, 1, 1]), "b": PerStep(10.0, [0, 1, 0, 0]), "c": PerStep(3.0, [0, 0, 1, 1], discounted=False)}
    costs = objective.of(dyn, scene)(np.full((2, H), KEEP))
    discounted = 2.0 * (1 + 0.5 + 0.25 + 0.125) + 10.0 * 0.5
    np.testing.assert_allclose(costs, discounted + 3.0 * 2)
    objective.terms["b"].weight = 0.0
    np.testing.assert_allclose(objective.of(dyn, scene)(np.full((2, H), KEEP)), discounted - 5.0 + 6.0)


def test_the_ttc_terms_are_eq_6_together():
    """VehicleTTC + lambda x EdgeTTC on the same states is eq. 6's cost, to the bit."""
    env, hist = env_after(3)
    rng = np.random.default_rng(0)
    states = rng.normal(size=(1, 5, H, 4, 6)) * [5.0, 2.0, 3.0, 1.0, 1.0, 1.0] + [0.0, 4.0, 20.0, 0.0, 0.0, 0.0]
    p = Predicted(states, np.zeros((5, H), dtype=int), np.zeros((1, 5, H), dtype=bool), Scene.observe(env, hist.array()))
    vehicle, edges = VehicleTTC(weight=1.0), EdgeTTC(weight=0.3, edge_margin_m=1.0)
    from pipeline.planning.cost import TTCCost

    whole = TTCCost(t_safe_s=5.0, d_s_m=0.5, lam=0.3, edge_margin_m=1.0, circles=3).of_states(states, env.road_edges_y)
    np.testing.assert_array_equal(vehicle.weight * vehicle(p) + edges.weight * edges(p), whole)


def test_a_crash_costs_its_weight_per_step_undiscounted():
    crashed = np.zeros((1, 2, H), dtype=bool)
    crashed[0, 1, 2:] = True
    env, hist = env_after(3)
    p = Predicted(np.zeros((1, 2, H, 4, 6)), np.zeros((2, H), dtype=int), crashed, Scene.observe(env, hist.array()))
    term = Crash(weight=1e6)
    assert not term.discounted
    np.testing.assert_array_equal(term(p), crashed.astype(float))


def test_a_bad_term_value_is_refused_naming_it():
    from pipeline.errors import ConfigError

    with pytest.raises(ConfigError, match=r"^weight: must be >= 0, got -1"):
        VehicleTTC(weight=-1.0)
    with pytest.raises(ConfigError, match=r"^circles: must be >= 1, got 0"):
        VehicleTTC(weight=1.0, circles=0)
    with pytest.raises(ConfigError, match=r"^risk: must be one of"):
        ttc_objective(risk="worst")


def test_the_objective_declares_its_floor_only_where_no_plan_can_cost_less_and_a_call_draws_nothing():
    env, hist = env_after(3)
    scene = Scene.observe(env, hist.array())
    dyn = learned(env)
    dyn.prepare(scene)
    assert dyn.draws is False
    assert COST.of(dyn, scene).floor == 0.0
    assert ttc_objective(predicted=True, terms={"envelope": {"_target_": "pipeline.planning.terms.Envelope", "weight": 100.0}}).of(dyn, scene).floor == 0.0

    class Value:  # a terminal value: a network's output has no bound
        weight = 1.0

        def __call__(self, predicted):
            return np.zeros(predicted.states.shape[:2])

    assert COST.of(dyn, scene, Value()).floor == -np.inf

    class Undeclared(Crash):  # a term that does not say its costs are non-negative
        nonnegative = False

    keys = {"discount": COST.discount, "tail_steps": COST.tail_steps, "risk": COST.risk, "risk_alpha": COST.risk_alpha}
    assert Objective({**COST.terms, "other": Undeclared(weight=1.0)}, **keys).of(dyn, scene).floor == -np.inf


def test_dynamics_that_sample_from_an_ensemble_draw_and_the_expectation_does_not():
    env, _ = env_after(3)
    ensemble = EnsemblePredictor("ensemble", "cav", 5, {"_target_": "pipeline.predictors.models.LinReg"}, members=3)
    f_hdv = make_predictor("linreg", "hdv", 5)
    for propagation, draws in (("expectation", False), ("ts1", True), ("tsinf", True)):
        dyn = LearnedDynamics(ensemble, f_hdv, env.scenario, np.random.default_rng(0), particles=2, propagation=propagation)
        assert dyn.draws is draws, propagation
    assert TrueDynamics().draws is False


@pytest.mark.parametrize("term", [VehicleTTC, EdgeTTC, Crash, Envelope])
def test_the_terms_that_declare_non_negative_costs_give_none_below_zero_and_take_no_negative_weight(term):
    assert term.nonnegative
    assert typing.get_type_hints(term, include_extras=True)["weight"] == NonNegativeFloat
    env, hist = env_after(3)
    scene = Scene.observe(env, hist.array())
    rng = np.random.default_rng(0)
    base = scene.history[-1, :, :6]
    states = np.broadcast_to(base, (2, 64, H, *base.shape)).copy()
    states[..., 0:2] += rng.normal(0, 4.0, states[..., 0:2].shape)  # positions around the scene, overlaps included
    states[..., 2:4] += rng.normal(0, 8.0, states[..., 2:4].shape)  # velocities every way, towards the edges too
    actions = rng.integers(0, 9, size=(64, H))
    node = {"weight": 1.0} if term is not Crash else {"weight": 1.0, "predicted": True}
    costs = term(**node)(Predicted(states, actions, np.zeros(states.shape[:3], dtype=bool), scene))
    assert costs.shape == states.shape[:3] and (costs >= 0).all() and (costs > 0).any()
