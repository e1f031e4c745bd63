"""Optimizers (the obj_fun contract), the dynamics backends and the MPC agent."""

import copy

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import pipeline.config  # noqa: F401  (registers the config schema Hydra composes against)
from pipeline import components
from pipeline.data.recorder import EpisodeRecorder
from pipeline.data.windows import build_windows
from pipeline.planning.agents import MPCAgent
from pipeline.planning.dynamics import KnownEgoDynamics, LearnedDynamics, ObservationWindow, Scene, TrueDynamics
from pipeline.planning.optimizers import CEM, RandomShooting, constant_sequences, sample_sequences
from pipeline.sim.actions import KEEP, LEFT, RIGHT, action_controls, decompose
from pipeline.sim.env import CrashImminentEnv
from tests.conftest import CONF_DIR, make_predictor

H = 4
COST = components.build(OmegaConf.to_container(OmegaConf.load(CONF_DIR / "planner/cost/ttc.yaml")), "planner.cost")
OPTIMIZERS = sorted(p.stem for p in (CONF_DIR / "planner/optimizer").glob("*.yaml"))


def rs(n, horizon, rng, constant_candidates=False):
    return RandomShooting(n, horizon, constant_candidates, rng)


def cem(n, horizon, rng, iterations=3, alpha=0.1, constant_candidates=False):
    return CEM(n, horizon, iterations, alpha, constant_candidates, rng)


def registered(name, n, horizon, rng, **overrides):
    """The optimizer of conf/planner/optimizer/<name>.yaml with n and horizon set."""
    node = OmegaConf.to_container(OmegaConf.load(CONF_DIR / f"planner/optimizer/{name}.yaml"))
    node.update(n=n, horizon=horizon, **overrides)
    return components.build(node, "planner.optimizer", {"rng": lambda: rng})


def mpc(dynamics, optimizer, tail_steps=0, warm_start=False, window=5, particles=1, risk="mean", risk_alpha=0.1, crash_check=False):
    return MPCAgent(
        dynamics, optimizer, COST, discount=0.99, tail_steps=tail_steps, crash_cost=1e6, warm_start=warm_start,
        particles=particles, propagation="expectation", risk=risk, risk_alpha=risk_alpha, window=window,
        crash_check=crash_check,
    )  # fmt: skip


class Recorder:
    """An objective that records every batch it is asked to score."""

    def __init__(self, fn):
        self.fn, self.batches = fn, []

    def __call__(self, actions):
        self.batches.append(np.array(actions, copy=True))
        return self.fn(actions)


def non_keep_count(actions):
    return (np.asarray(actions) != KEEP).sum(axis=1).astype(float)


# --- optimizers ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "make",
    [
        lambda rng, cc: rs(7, H, rng, constant_candidates=cc),
        lambda rng, cc: cem(7, H, rng, iterations=3, constant_candidates=cc),
    ],
    ids=["random_shooting", "cem"],
)
@pytest.mark.parametrize("constant_candidates", [False, True])
def test_optimizers_respect_the_contract(make, constant_candidates):
    obj = Recorder(lambda a: np.random.default_rng(1).random(len(a)))
    best = make(np.random.default_rng(0), constant_candidates).optimize(obj)
    assert best.shape == (H,)
    assert np.issubdtype(best.dtype, np.integer)
    assert np.all((best >= 0) & (best < 9))
    assert obj.batches
    for i, batch in enumerate(obj.batches):
        assert batch.ndim == 2 and batch.shape[1] == H
        assert np.issubdtype(batch.dtype, np.integer)
        assert batch.min() >= 0 and batch.max() < 9
        extra = 9 if constant_candidates and i == 0 else 0
        assert len(batch) == 7 + extra
    # the returned sequence was one of the scored ones
    assert any((batch == best).all(axis=1).any() for batch in obj.batches)


def test_constant_sequences():
    seqs = constant_sequences(3)
    assert seqs.shape == (9, 3)
    np.testing.assert_array_equal(seqs[:, 0], np.arange(9))
    assert (seqs == seqs[:, :1]).all()


def test_random_shooting_returns_the_argmin_of_the_scored_batch():
    obj = Recorder(lambda a: np.random.default_rng(5).permutation(len(a)).astype(float))
    best = rs(20, H, np.random.default_rng(0)).optimize(obj)
    (batch,) = obj.batches
    np.testing.assert_array_equal(best, batch[int(np.argmin(obj.fn(batch)))])


def test_random_shooting_finds_keep_keep_among_the_constant_candidates():
    # cost = number of non-keep actions: 0 only for keep/keep held the whole horizon, which
    # the constant candidates contain; uniform sampling would need (1/9)^8 luck
    for seed in range(3):
        best = rs(10, 8, np.random.default_rng(seed), constant_candidates=True).optimize(non_keep_count)
        np.testing.assert_array_equal(best, np.full(8, KEEP))
    best = rs(10, 8, np.random.default_rng(0)).optimize(non_keep_count)
    assert non_keep_count(best[None])[0] > 0  # without them it is not found


def test_random_shooting_is_reproducible_from_its_rng():
    obj = lambda a: (a * np.arange(1, H + 1)).sum(axis=1).astype(float)  # noqa: E731
    a = rs(15, H, np.random.default_rng(42)).optimize(obj)
    b = rs(15, H, np.random.default_rng(42)).optimize(obj)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cem_converges_to_the_best_sequence_of_a_separable_objective(seed):
    target = np.array([2, 7, 0, 5, 8, 3])
    obj = Recorder(lambda a: (np.asarray(a) != target).sum(axis=1).astype(float))
    best = cem(90, len(target), np.random.default_rng(seed), iterations=6).optimize(obj)
    np.testing.assert_array_equal(best, target)
    # the first (uniform) batch does not contain it (9^6 sequences): CEM's refits found it
    first_batch_best = obj.fn(obj.batches[0]).min()
    assert first_batch_best > 0


def test_cem_keeps_the_best_sequence_seen_across_iterations():
    # costs that get worse every call: the best is in the first batch and must be kept
    calls = []

    def obj(a):
        calls.append(len(calls))
        return non_keep_count(a) + 100.0 * len(calls)

    rec = Recorder(obj)
    best = cem(20, H, np.random.default_rng(0), iterations=4).optimize(rec)
    first = rec.batches[0]
    np.testing.assert_array_equal(best, first[int(np.argmin(non_keep_count(first)))])


def test_cem_refits_towards_the_elite():
    # objective that prefers action 6 everywhere: later batches sample it much more often
    obj = Recorder(lambda a: (np.asarray(a) != 6).sum(axis=1).astype(float))
    cem(90, 5, np.random.default_rng(0), iterations=3, alpha=0.1).optimize(obj)
    share = [float((b == 6).mean()) for b in obj.batches]
    assert share[0] < 0.2 and share[0] < share[1] < share[2] and share[2] > 0.4


# --- ObservationWindow ----------------------------------------------------------------------------------


def test_observation_window_pads_with_the_first_state_and_zero_commands():
    obs0 = np.arange(36, dtype=float).reshape(4, 9) + 1.0  # nonzero everywhere, controls too
    hist = ObservationWindow(5)
    hist.reset(obs0)
    arr = hist.array()
    assert arr.shape == (5, 4, 9)
    np.testing.assert_array_equal(arr[-1], obs0)
    for k in range(4):
        np.testing.assert_array_equal(arr[k, :, :6], obs0[:, :6])
        np.testing.assert_array_equal(arr[k, :, 6:9], 0.0)
    # pushing slides the window, oldest first, and the caller's array is copied
    obs1 = obs0 + 100.0
    hist.push(obs1)
    obs1[:] = -1.0
    arr = hist.array()
    np.testing.assert_array_equal(arr[-1], obs0 + 100.0)
    np.testing.assert_array_equal(arr[-2], obs0)
    for k in range(6):
        hist.push(obs0 + 1000.0 * k)
    arr = hist.array()
    assert arr.shape == (5, 4, 9)
    np.testing.assert_array_equal(arr[:, 0, 0], obs0[0, 0] + 1000.0 * np.arange(1, 6))
    # a reset forgets the previous episode
    hist.reset(obs0)
    np.testing.assert_array_equal(hist.array()[-1], obs0)
    np.testing.assert_array_equal(hist.array()[0, :, 6:9], 0.0)


# --- optimizer contract, every registered optimizer ---------------------------------------------


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_every_registered_optimizer_keeps_its_best_and_is_reproducible(name):
    obj = Recorder(non_keep_count)
    best = registered(name, 12, H, np.random.default_rng(3)).optimize(obj)
    scored = np.concatenate(obj.batches)
    assert non_keep_count(best[None])[0] == non_keep_count(scored).min()  # the best it scored
    again = registered(name, 12, H, np.random.default_rng(3)).optimize(non_keep_count)
    np.testing.assert_array_equal(best, again)  # same seed, same plan


ITERATIVE = [name for name in OPTIMIZERS if "iterations" in OmegaConf.load(CONF_DIR / f"planner/optimizer/{name}.yaml")]


@pytest.mark.parametrize("name", ITERATIVE)
@pytest.mark.parametrize("seed", range(5))
def test_every_iterative_optimizer_finds_the_optimum_of_a_toy_objective(name, seed):
    """A piecewise-constant optimum (as an escape is: swerve, then hold) among 9^6 sequences,
    found from 90 samples an iteration (uniform sampling of the same budget: p ~ 1e-3)."""
    target = np.array([6, 6, 6, 2, 2, 2])
    best = registered(name, 90, len(target), np.random.default_rng(seed), iterations=6).optimize(
        lambda a: (np.asarray(a) != target).sum(axis=1).astype(float)
    )
    np.testing.assert_array_equal(best, target)


def test_icem_and_mppi_carry_their_distributions_to_the_next_decision_until_reset():
    target = np.array([6, 6, 6, 2, 2, 2])
    obj = lambda a: (np.asarray(a) != target).sum(axis=1).astype(float)  # noqa: E731
    for name in ("icem", "mppi"):
        opt = registered(name, 90, len(target), np.random.default_rng(0), iterations=6)
        opt.optimize(obj)
        first = Recorder(obj)
        opt.optimize(first)  # warm: the first batch already leans towards the shifted target
        warm = float((first.batches[0][:, :2] == 6).mean())
        opt.reset()
        cold = Recorder(obj)
        opt.optimize(cold)
        assert warm > 0.4 and float((cold.batches[0][:, :2] == 6).mean()) < 0.25, name


@pytest.mark.parametrize("correlation", [0.0, 0.5, 0.8])
def test_correlated_sampling_repeats_the_previous_action_as_often_as_asked(correlation):
    # a step repeats with probability c, else it is drawn uniformly (and repeats by chance, 1/9)
    draws = sample_sequences(np.full((6, 9), 1 / 9), 20000, np.random.default_rng(0), correlation)
    repeats = float((draws[:, 1:] == draws[:, :-1]).mean())
    assert repeats == pytest.approx(correlation + (1 - correlation) / 9, abs=0.01)
    assert np.bincount(draws.ravel(), minlength=9) / draws.size == pytest.approx(np.full(9, 1 / 9), abs=0.01)


def scored_rows(recorder):
    return [row.tobytes() for batch in recorder.batches for row in batch]


def test_icem_scores_no_sequence_twice_in_a_decision_and_never_more_than_without_distinct():
    # a peaked warm start (one elite of 8) would make most samples repeat the previous plan
    target = np.array([6, 6, 2])
    obj = lambda a: (np.asarray(a) != target).sum(axis=1).astype(float)  # noqa: E731
    counts = {}
    for distinct in (True, False):
        opt = registered("icem", 8, 3, np.random.default_rng(1), iterations=2, constant_candidates=True, distinct=distinct)
        repeats, evaluations = 0, 0
        for _ in range(20):  # decisions, each warm-started from the last
            rec = Recorder(obj)
            best = opt.optimize(rec, x0=np.array([6, 2, KEEP]))
            rows = scored_rows(rec)
            repeats, evaluations = repeats + len(rows) - len(set(rows)), evaluations + len(rows)
            assert obj(best[None])[0] == min(obj(b).min() for b in rec.batches)  # the best it scored
        counts[distinct] = repeats, evaluations
    assert counts[True][0] == 0
    assert counts[False][0] > counts[False][1] // 3  # the waste it removes
    assert counts[True][1] <= counts[False][1]


def test_icem_scores_each_sequence_once_when_the_horizon_has_fewer_than_asked():
    rec = Recorder(lambda a: np.abs(np.asarray(a)[:, 0] - 4.0))
    best = registered("icem", 20, 1, np.random.default_rng(0), iterations=3).optimize(rec)
    rows = scored_rows(rec)
    assert sorted(rows) == sorted(np.arange(9, dtype=np.int64).reshape(9, 1)[i].tobytes() for i in range(9))
    assert best.tolist() == [4]


def test_icem_keeps_the_costs_of_the_elites_it_carries_within_a_decision():
    # iteration 2's population holds iteration 1's kept elites: looked up, not sent again
    rec = Recorder(non_keep_count)
    registered("icem", 10, H, np.random.default_rng(2), iterations=3, keep_elites=1.0).optimize(rec)
    rows = scored_rows(rec)
    assert len(rec.batches) == 3 and len(rows) == len(set(rows))


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_every_registered_optimizer_uses_its_warm_start(name):
    # the unique optimum is a sequence uniform sampling essentially never proposes (9^-8):
    # given as x0 it is scored and returned; without it, not found
    target = np.array([0, 8, 0, 8, 0, 8, 0, 8])
    obj = lambda a: (np.asarray(a) != target).sum(axis=1).astype(float)  # noqa: E731
    opt = registered(name, 10, len(target), np.random.default_rng(0))
    np.testing.assert_array_equal(opt.optimize(obj, x0=target), target)
    opt.reset()
    assert obj(opt.optimize(obj)[None])[0] > 0


def test_agent_warm_starts_from_its_shifted_plan_and_forgets_it_per_episode():
    env, _ = env_after(0)
    obs = env.state_matrix()

    class Spy:
        def __init__(self):
            self.x0s, self.resets = [], 0

        def reset(self):
            self.resets += 1

        def optimize(self, obj_fun, x0=None):
            self.x0s.append(None if x0 is None else np.asarray(x0).copy())
            return np.array([1, 2, 3, 5])

    spy = Spy()
    agent = mpc(learned(env), spy, warm_start=True)
    agent.reset(env, obs)
    agent.act(env, obs)
    agent.act(env, obs)
    assert spy.x0s[0] is None
    np.testing.assert_array_equal(spy.x0s[1], [2, 3, 5, KEEP])  # shifted one step, keep/keep appended
    agent.reset(env, obs)
    agent.act(env, obs)
    assert spy.resets == 2 and spy.x0s[2] is None
    off = Spy()
    agent = mpc(learned(env), off)  # warm_start false: the paper's planner, x0 never given
    agent.reset(env, obs)
    agent.act(env, obs)
    agent.act(env, obs)
    assert off.x0s == [None, None]


# --- LearnedDynamics ---------------------------------------------------------------------------


def fresh_pair(window=5):
    torch.manual_seed(0)
    return make_predictor("linreg", "cav", window), make_predictor("linreg", "hdv", window)


def learned(env, window=5):
    f_cav, f_hdv = fresh_pair(window)
    return LearnedDynamics(f_cav, f_hdv, env.scenario, np.random.default_rng(0))


# the scripted lane change of the paper's scenario, fixed (the defaults draw it per episode)
SCRIPTED = {"side_left": {"lane_change_start_s": 0.2, "lane_change_duration_s": 2.0, "at_fault_ahead_m": 1.0}}


def env_after(steps, family="side_left", seed=0, actions=None, scripted=False):
    env = CrashImminentEnv(config={"family": family, **({family: SCRIPTED[family]} if scripted else {})})
    obs, _ = env.reset(seed=seed)
    hist = ObservationWindow(5)
    hist.reset(obs)
    for k in range(steps):
        obs, *_ = env.step(int(actions[k]) if actions is not None else KEEP)
        hist.push(obs)
    return env, hist


def objective(env, hist, dyn, tail_steps=0):
    """The MPC agent's objective at the current state: (B, H) -> (B,)."""
    scene = Scene.observe(env, hist.array() if hist is not None else None)
    dyn.prepare(scene)
    return mpc(dyn, None, tail_steps=tail_steps).objective(scene)


def test_learned_rollout_has_a_particle_axis_and_every_vehicle():
    env, hist = env_after(3)
    dyn = learned(env)
    dyn.prepare(Scene.observe(env, hist.array()))
    out = dyn.rollout(np.random.default_rng(0).integers(9, size=(11, H)))
    assert out.states.shape == (1, 11, H, 4, 6)  # (P, B, H, V, features)
    assert not out.crashed.any() and out.valid.all()
    # the HDV rows are the same for every candidate: they do not depend on the CAV's actions
    np.testing.assert_array_equal(out.states[0, 0, :, 1:], out.states[0, 5, :, 1:])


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
            0.99**t * float(COST(cav[i, t, 0:2], cav[i, t, 2:4], hdv[:, t, 0:2], hdv[:, t, 2:4], env.road_edges_y))
            for t in range(H)
        )
        assert costs[i] == pytest.approx(expect, rel=1e-10)


def test_hdv_future_is_predicted_once_per_prepare(monkeypatch):
    env, hist = env_after(3)
    dyn = learned(env)
    calls = []
    rollout = dyn.f_hdv.rollout

    def counting(states, past=None, future=None, horizon=None, **kwargs):
        calls.append((np.shape(states), horizon))
        return rollout(states, past, future, horizon, **kwargs)

    monkeypatch.setattr(dyn.f_hdv, "rollout", counting)
    cost_of = objective(env, hist, dyn)
    actions = np.random.default_rng(0).integers(9, size=(8, H))
    first = cost_of(actions)
    cost_of(actions[:3])
    cost_of(np.random.default_rng(1).integers(9, size=(20, H)))
    assert calls == [((3, 5, 6), H)]  # all HDVs, one batch, not per candidate
    # a new decision predicts again (and the result depends on the new history)
    cost_of = objective(env, hist, dyn)
    np.testing.assert_allclose(cost_of(actions), first)
    assert len(calls) == 2


def test_tail_steps_extend_the_scored_horizon_with_keep():
    env, hist = env_after(3)
    dyn = learned(env)
    cost_of = objective(env, hist, dyn, tail_steps=2)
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
        assert COST.of_states(states, (-2.0, 10.0)).shape == (1, 4, H)
    # adding a far, receding HDV changes nothing
    base = rng.normal(size=(1, 2, H, 4, 6))
    far = np.concatenate([base, np.broadcast_to([500.0, 4.0, 60.0, 0.0, 0.0, 0.0], (1, 2, H, 1, 6))], axis=3)
    np.testing.assert_allclose(COST.of_states(far, (-2.0, 10.0)), COST.of_states(base, (-2.0, 10.0)))


def test_planner_inputs_equal_the_training_windows():
    """What the MPC agent feeds f_CAV / f_HDV at step t equals the training sample at t built
    from the recorded episode (padding, command alignment, HDV order)."""
    actions = [8, 8, 5, 2, 0, 3, 7, 4, 1, 6]
    env = CrashImminentEnv(config={"family": "side_right"})
    obs, info = env.reset(seed=4)
    dyn = learned(env)
    prepared = []
    prepare = dyn.prepare

    def capture(scene):
        prepare(scene)
        prepared.append((dyn.cav_states.copy(), dyn.past_controls.copy(), float(dyn.wheel), dyn.hdv_states.copy()))

    dyn.prepare = capture
    script = iter(actions)

    class Scripted:  # the agent plans, but executes the scripted action
        def reset(self):
            pass

        def optimize(self, obj_fun, x0=None):
            obj_fun(np.zeros((1, H), dtype=int))
            return np.full(H, next(script))

    agent = mpc(dyn, Scripted())
    agent.reset(env, obs)
    rec = EpisodeRecorder()
    rec.start(obs, seed=4, family=info["family"], speed=20.0)
    for _ in actions:
        a = agent.act(env, obs)
        obs, *_ = env.step(a)
        rec.step(a, obs)
    rec.end(None)
    frame = rec.frame()
    cav_w = build_windows(frame, 5, "cav")
    hdv_w = build_windows(frame, 5, "hdv")
    n = len(actions)
    assert len(prepared) == n and len(cav_w) == n
    hdv_states = hdv_w.states.reshape(3, n, 5, 6)
    for t, (cav_states, past_controls, wheel, hdvs) in enumerate(prepared):
        np.testing.assert_allclose(cav_states, cav_w.states[t])
        np.testing.assert_allclose(past_controls, cav_w.controls[t, :-1])
        # the command of the action evaluated at t is the window's last command
        planned = action_controls(np.array([[actions[t]]]), wheel, env.scenario)[0, 0]
        np.testing.assert_allclose(planned, cav_w.controls[t, -1])
        np.testing.assert_allclose(hdvs, hdv_states[:, t])
    assert np.any(cav_w.controls[:, :, 1] != 0)  # the steering really moved


class Fixed:
    """An optimizer stub: scores one batch, returns a fixed (non-constant) plan."""

    def __init__(self, plan):
        self.plan, self.calls = np.asarray(plan), 0

    def reset(self):
        pass

    def optimize(self, obj_fun, x0=None):
        self.calls += 1
        assert obj_fun(self.plan[None]).shape == (1,)
        return self.plan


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


def test_known_ego_rollout_is_the_cavs_true_motion_and_the_learned_hdv_future():
    """KnownEgoDynamics: the CAV row of every candidate is what the env does under that
    sequence (positions, and velocities and accelerations as the observation builds them);
    the HDV rows are f_HDV's prediction, as in LearnedDynamics."""
    env, hist = env_after(6, seed=2, actions=[KEEP, 5, 5, 1, 0, KEEP])  # the wheel is off centre
    f_cav, f_hdv = fresh_pair(5)
    dyn = KnownEgoDynamics(f_hdv, env.scenario, np.random.default_rng(0))
    scene = Scene.observe(env, hist.array())
    dyn.prepare(scene)
    before = env.state_matrix().copy(), copy.deepcopy(env.vehicle.dynamics)
    actions = np.array([[2, 2, 5, 5, 4, 4], [0, 3, 3, 1, 1, 0], [4, 4, 4, 4, 4, 4]])
    out = dyn.rollout(actions)
    assert out.states.shape == (1, 3, 6, 4, 6) and out.valid.all()
    for i, seq in enumerate(actions):
        sim = copy.deepcopy(env)
        for k, action in enumerate(seq):
            sim.step(int(action))
            np.testing.assert_allclose(out.states[0, i, k, 0], sim.state_matrix()[0, :6], rtol=0, atol=1e-9)
    learned_dyn = LearnedDynamics(f_cav, f_hdv, env.scenario, np.random.default_rng(0))
    learned_dyn.prepare(scene)
    np.testing.assert_array_equal(out.states[..., 1:, :], learned_dyn.rollout(actions).states[..., 1:, :])
    np.testing.assert_array_equal(env.state_matrix(), before[0])  # the env is untouched
    assert all(getattr(env.vehicle.dynamics, k) == getattr(before[1], k) for k in ("x", "y", "psi", "v", "beta", "r", "delta"))
    assert env.steps == 6


# --- TrueDynamics and the MPC agent on it ----------------------------------------------------


def test_true_dynamics_does_not_touch_the_env_and_charges_crashes():
    env, _ = env_after(12, seed=3)
    before = env.state_matrix().copy()
    dyn = TrueDynamics()
    costs = objective(env, None, dyn)(constant_sequences(10))
    np.testing.assert_array_equal(env.state_matrix(), before)
    assert env.steps == 12
    assert costs.shape == (9,)
    left, straight, right = [costs[[3 * lon + lat for lon in range(3)]] for lat in range(3)]
    assert np.all(left >= 1e6) and straight[1] >= 1e6  # steering left or keep/keep crash within 10 steps
    assert np.all(right < 1e6)  # every swerve right survives them
    out = dyn.rollout(constant_sequences(10))
    assert out.states.shape == (1, 9, 10, 4, 6)
    # a crashed rollout is flagged from its collision step on, and its later states do not count
    assert out.crashed[0, KEEP].any() and (out.crashed[0, KEEP] == ~out.valid[0, KEEP]).all()
    k = int(np.argmax(out.crashed[0, KEEP]))
    assert out.crashed[0, KEEP, k:].all() and not out.crashed[0, KEEP, :k].any()


@pytest.mark.parametrize("seed", [0, 3])
def test_mpc_on_true_dynamics_swerves_away_from_the_at_fault(seed):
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
    objective_of = agent.objective

    def spy(scene):
        cost_of = objective_of(scene)

        def recorded(actions):
            costs = cost_of(actions)
            scored.append((actions, costs))
            return costs

        return recorded

    agent.objective = spy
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


def test_risk_aggregates_particle_costs():
    from pipeline.planning.agents import aggregate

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

        def rollout(self, actions, particles, propagation):
            assert particles == 3
            b, h = actions.shape
            states = np.broadcast_to(self.base, (particles, b, h, *self.base.shape)).copy()
            # candidate 0: safe in two particles, a near-miss in one; candidate 1: mildly risky in all
            states[2, 0, :, 1, 0:2] = states[2, 0, :, 0, 0:2] + [15.0, 0.0]
            states[2, 0, :, 1, 2:4] = states[2, 0, :, 0, 2:4] - [10.0, 0.0]
            states[:, 1, :, 1, 0:2] = states[:, 1, :, 0, 0:2] + [12.0, 0.0]
            states[:, 1, :, 1, 2:4] = states[:, 1, :, 0, 2:4] - [5.0, 0.0]
            mask = np.zeros((particles, b, h), dtype=bool)
            from pipeline.planning.dynamics import Rollout

            return Rollout(states, crashed=mask, valid=~mask)

    scene = Scene.observe(env, hist.array())
    dyn = ThreeFutures()
    dyn.prepare(scene)
    by_risk = {}
    for risk in ("mean", "max"):
        costs = mpc(dyn, None, particles=3, risk=risk).objective(scene)(np.zeros((2, H), dtype=int))
        by_risk[risk] = costs
    assert int(np.argmin(by_risk["mean"])) == 0  # on average candidate 0 is safer ...
    assert int(np.argmin(by_risk["max"])) == 1  # ... but its worst particle is worse: max avoids it


def test_crash_check_charges_a_predicted_collision_as_a_crash():
    """A stub backend: candidate 0 drives into the vehicle ahead at step 2 of 4 (through it:
    the TTC cost sees the overlap for one step only), candidate 1 stays inside the follower's
    safety distance all along without touching it. By TTC alone the collision is cheaper; with
    `crash_check` it costs crash_cost per step from the collision on."""
    env, hist = env_after(3)
    from pipeline.planning.dynamics import Rollout

    class TwoFutures:
        def prepare(self, scene):
            self.base = scene.history[-1, :, :6].copy()

        def rollout(self, actions, particles, propagation):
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
    ttc_only = mpc(dyn, None).objective(scene)(actions)
    checked = mpc(dyn, None, crash_check=True).objective(scene)(actions)
    assert ttc_only[0] < ttc_only[1]  # by TTC alone the collision looks cheaper
    assert checked[1] == pytest.approx(ttc_only[1])  # no collision: nothing added
    assert checked[0] == pytest.approx(ttc_only[0] + 1e6 * 2)  # steps 2 and 3 charged
    assert int(np.argmin(checked)) == 1


def test_intent_hypotheses_move_one_adjacent_driver_each_towards_the_cav():
    from pipeline.planning.intents import lane_change_profile, with_intents

    current = np.array(
        [
            [0.0, 4.0, 20, 0, 0, 0],  # the CAV
            [3.0, 8.0, 20, 0, 0, 0],  # alongside in the next lane: a candidate
            [-12.0, 0.0, 20, 0, 0, 0],  # the other next lane, 12 m behind: a candidate
            [10.0, 4.0, 20, 0, 0, 0],  # ahead in the CAV's own lane: not one
            [40.0, 8.0, 20, 0, 0, 0],  # in the next lane but 40 m ahead: not one
        ]
    )
    h, b = 50, 3
    nominal = np.broadcast_to(current, (1, b, h, *current.shape)).copy()
    out, weights = with_intents(nominal, current, probability=0.2, duration_s=2.0, range_m=15.0, dt_s=0.05)
    assert out.shape == (3, b, h, 5, 6)
    np.testing.assert_allclose(weights, [0.8, 0.1, 0.1])
    np.testing.assert_array_equal(out[0], nominal[0])  # the nominal future untouched
    for particle, row in ((1, 1), (2, 2)):
        moved = out[particle]
        others = [r for r in range(5) if r != row]
        np.testing.assert_array_equal(moved[:, :, others], nominal[0][:, :, others])  # only that driver
        np.testing.assert_allclose(moved[:, -1, row, 1], 4.0)  # lane change completed on the CAV's y
        np.testing.assert_allclose(moved[:, :, row, 0], nominal[0][:, :, row, 0])  # longitudinal kept
    d, v, a = lane_change_profile(np.array([4.0]), 50, 0.05, 2.0)
    assert d[0, 19] == pytest.approx(2.0)  # half way at 1 s
    assert v[0].max() == pytest.approx(np.pi, rel=2e-3)  # peak lateral speed pi * 4 / (2 * 2) m/s, less the differencing
    np.testing.assert_allclose(np.diff(d[0]) / 0.05, v[0, 1:])  # backward differences, as observed
    np.testing.assert_allclose(np.diff(v[0]) / 0.05, a[0, 1:])
    assert v[0, 0] == pytest.approx(d[0, 0] / 0.05) and (v[0, 40:] == 0.0).all()  # from rest; at rest once done
    # no candidate: the input unchanged, weight 1
    alone, w = with_intents(nominal[:, :, :, [0, 3]], current[[0, 3]], 0.2, 2.0, 15.0, 0.05)
    assert alone.shape[0] == 1 and w.tolist() == [1.0]


def test_intents_make_the_agent_hedge_against_the_driver_alongside():
    """A scene where the nominal future is safe for keeping on and the driver alongside would,
    by coming over, hit a CAV that keeps on: with intents, keeping on costs more than braking
    out of its way; without, it does not."""
    from pipeline.planning.dynamics import Rollout

    current = np.array([[0.0, 4.0, 20, 0, 0, 0], [0.0, 8.0, 20, 0, 0, 0]])

    class Straight:  # the CAV keeps 20 m/s, or brakes at 8 m/s^2 (action 0); the HDV keeps on
        def prepare(self, scene):
            pass

        def rollout(self, actions, particles, propagation):
            b, h = actions.shape
            t = 0.05 * np.arange(1, h + 1)
            states = np.broadcast_to(current, (1, b, h, 2, 6)).copy()
            states[0, :, :, 1, 0] = 20 * t
            braking = (actions == 0).all(axis=1)
            states[0, :, :, 0, 0] = np.where(braking[:, None], 20 * t - 4 * t**2, 20 * t)
            states[0, :, :, 0, 2] = np.where(braking[:, None], 20 - 8 * t, 20)
            mask = np.zeros((1, b, h), dtype=bool)
            return Rollout(states, crashed=mask, valid=~mask)

    history = np.zeros((5, 2, 9))
    history[:, :, :6] = current
    scene = Scene(history=history, edges_y=(-2.0, 10.0))
    plans = np.array([[KEEP] * 40, [0] * 40])  # keep on, brake
    dyn = Straight()
    plain = mpc(dyn, None, crash_check=True).objective(scene)(plans)
    hedging = MPCAgent(
        dyn, None, COST, discount=0.99, tail_steps=0, crash_cost=1e6, warm_start=False, particles=1,
        propagation="expectation", risk="mean", risk_alpha=0.1, window=5, crash_check=True,
        intent_probability=0.1, intent_duration_s=2.0, intent_range_m=15.0,
    ).objective(scene)(plans)  # fmt: skip
    assert plain[0] <= plain[1]  # nominally keeping on is fine
    assert hedging[0] > hedging[1] + 1e4  # the driver coming over would hit it: brake


@pytest.mark.parametrize(
    "cav_y, hdvs, expected",
    [
        (4.0, [], False),  # the middle lane, nobody beside
        (4.0, [(2.0, 8.0)], False),  # one side taken, the other lane free
        (4.0, [(2.0, 8.0), (-1.0, 0.0)], True),  # both next lanes taken alongside (`double`)
        (4.0, [(2.0, 8.0), (30.0, 0.0)], False),  # the other lane's car is beyond range
        (4.0, [(2.0, 8.0), (5.0, 4.0)], False),  # a car ahead in the CAV's own lane blocks no side
        (0.0, [(1.0, 4.0)], True),  # the outer lane: the road edge on one side, a car on the other
        (0.0, [], False),  # the outer lane, the next one free
        (8.0, [(-14.0, 4.0)], True),  # the other outer lane, the car within range behind
    ],
)
def test_boxed_means_no_free_lane_beside_the_cav(cav_y, hdvs, expected):
    from pipeline.planning.intents import boxed

    current = np.array([[0.0, cav_y, 25, 0, 0, 0], *[[x, y, 25, 0, 0, 0] for x, y in hdvs]])
    assert boxed(current, (-2.0, 10.0), range_m=15.0, lane_width_m=4.0) is expected


def test_intents_when_boxed_hedge_only_where_the_cav_has_no_free_lane():
    """`intent_when=boxed`: the objective with a free lane beside the CAV is the one without
    intents; with both next lanes taken, the one with intents always on."""
    from pipeline.sim.config import ScenarioConfig

    scenario = ScenarioConfig()
    rng = np.random.default_rng(0)
    cav, hdv = fresh_pair()
    plans = rng.integers(0, 9, size=(12, 10))

    def costs(scene, **keys):
        agent = MPCAgent(
            LearnedDynamics(cav, hdv, scenario, rng), None, COST, discount=0.99, tail_steps=0, crash_cost=1e6,
            warm_start=False, particles=1, propagation="expectation", risk="mean", risk_alpha=0.1, window=5,
            crash_check=True, scenario=scenario, **keys,
        )  # fmt: skip
        agent.dynamics.prepare(scene)
        return agent.objective(scene)(plans)

    for others, is_boxed in (([(2.0, 8.0)], False), ([(2.0, 8.0), (-1.0, 0.0)], True)):
        history = np.zeros((5, 1 + len(others), 9))
        history[:, 0, :4] = [0.0, 4.0, 25.0, 0.0]
        for k, (x, y) in enumerate(others, start=1):
            history[:, k, :4] = [x, y, 25.0, 0.0]
        history[:, :, 0] += 25.0 * 0.05 * np.arange(-4, 1)[:, None]
        scene = Scene(history=history, edges_y=(-2.0, 10.0))
        hedged = dict(intent_probability=0.1, intent_duration_s=2.0, intent_range_m=15.0)
        when_boxed = costs(scene, intent_when="boxed", **hedged)
        np.testing.assert_array_equal(when_boxed, costs(scene, **hedged) if is_boxed else costs(scene))
        assert not np.array_equal(costs(scene, **hedged), costs(scene))  # the hypotheses do change the costs


def test_icem_short_plan_scores_under_a_third_of_short_plans_random_shooting():
    """Issue 13's iCEM target rests on this budget: the experiment's iCEM scores at most a third
    of the sequences x steps that short_plan's random shooting (n=30 + the 9 hold-one-action
    sequences) scores per decision, over warm-started decisions (the agent passes no x0)."""
    per_decision = {}
    for experiment in ("short_plan", "icem_short_plan"):
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose("plan_eval", [f"+experiment={experiment}"])
        node = OmegaConf.to_container(cfg.planner.optimizer, resolve=True)
        opt = components.build(node, "planner.optimizer", {"rng": lambda: np.random.default_rng(0)})
        steps = cfg.h + cfg.planner.tail_steps
        rows = []
        for decision in range(20):
            target = np.array([(decision + k) % 9 for k in range(cfg.h)])  # the cheapest plan moves each decision
            rec = Recorder(lambda a, t=target: (np.asarray(a) != t).sum(axis=1).astype(float))
            opt.optimize(rec)
            rows.append(len(scored_rows(rec)) * steps)
        per_decision[experiment] = np.mean(rows)
    assert per_decision["short_plan"] == (30 + 9) * 16  # 624, as benchmarks/planners.py counts it
    assert per_decision["icem_short_plan"] <= per_decision["short_plan"] / 3
