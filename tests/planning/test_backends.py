"""The dynamics backends (`prepare(scene)`, `rollout(actions) -> Rollout`): the learned
predictors, the CAV's own model, the true simulator, and the observation window they read."""

import copy

import numpy as np

from pipeline.data.recorder import EpisodeRecorder
from pipeline.data.windows import build_windows
from pipeline.planning.dynamics import KnownDynamics, KnownEgoDynamics, KnownHdvDynamics, LearnedDynamics, ObservationWindow, Scene, TrueDynamics
from pipeline.planning.optimizers import constant_sequences
from pipeline.planning.search import error_visible
from pipeline.sim.actions import KEEP, action_controls
from pipeline.sim.env import CrashImminentEnv
from tests.planning.helpers import H, env_after, fresh_pair, learned, mpc, objective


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


def test_learned_rollout_has_a_particle_axis_and_every_vehicle():
    env, hist = env_after(3)
    dyn = learned(env)
    dyn.prepare(Scene.observe(env, hist.array()))
    out = dyn.rollout(np.random.default_rng(0).integers(9, size=(11, H)))
    assert out.states.shape == (1, 11, H, 4, 6)  # (P, B, H, V, features)
    assert not out.crashed.any() and out.valid.all()
    # the HDV rows are the same for every candidate: they do not depend on the CAV's actions
    np.testing.assert_array_equal(out.states[0, 0, :, 1:], out.states[0, 5, :, 1:])


def test_rollouts_count_their_network_evaluations_per_decision():
    """Members (or sampled particles) x sequences x steps, since the last `prepare`."""
    env, hist = env_after(3)
    dyn = learned(env)
    dyn.prepare(Scene.observe(env, hist.array()))
    dyn.rollout(np.zeros((11, H), dtype=int))
    dyn.rollout(np.zeros((2, 2 * H), dtype=int))
    assert dyn.evaluations == 11 * H + 2 * 2 * H
    dyn.prepare(Scene.observe(env, hist.array()))
    assert dyn.evaluations == 0
    true = TrueDynamics()
    true.prepare(Scene.observe(env, hist.array()))
    true.rollout(np.zeros((3, 2), dtype=int))
    assert true.evaluations == 3 * 2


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


def test_known_hdv_rollout_is_the_learned_cav_beside_the_hdvs_true_future():
    """KnownHdvDynamics: the HDV rows are what the env's HDVs do while a CAV that touches
    nothing keeps on, whatever the candidate; the CAV rows are f_CAV's, as in LearnedDynamics."""
    env, hist = env_after(6, seed=2, actions=[KEEP, 5, 5, 1, 0, KEEP])
    f_cav, f_hdv = fresh_pair(5)
    dyn = KnownHdvDynamics(f_cav, f_hdv, env.scenario, np.random.default_rng(0))
    scene = Scene.observe(env, hist.array())
    dyn.prepare(scene)
    before = env.state_matrix().copy()
    actions = np.array([[2, 2, 5, 5, 4, 4], [0, 3, 3, 1, 1, 0]])
    out = dyn.rollout(actions)
    assert out.states.shape == (1, 2, 6, 4, 6) and out.valid.all()
    ids = list(env.observed_ids[1:])  # the window's rows: nearest first
    assert ids != sorted(ids)
    sim = copy.deepcopy(env)
    sim.vehicle.collidable = False
    for k in range(6):
        sim.step(KEEP)
        for i in range(2):
            np.testing.assert_allclose(out.states[0, i, k, 1:], sim.state_matrix()[ids, :6], rtol=0, atol=1e-9)
    learned_dyn = LearnedDynamics(f_cav, f_hdv, env.scenario, np.random.default_rng(0))
    learned_dyn.prepare(scene)
    np.testing.assert_array_equal(out.states[..., 0, :], learned_dyn.rollout(actions).states[..., 0, :])
    assert not np.allclose(out.states[..., 1:, :], learned_dyn.rollout(actions).states[..., 1:, :])
    np.testing.assert_array_equal(env.state_matrix(), before)  # the env is untouched
    assert env.steps == 6 and env.vehicle.collidable


def traffic_after_4_steps(config: dict, seed: int) -> tuple[CrashImminentEnv, ObservationWindow]:
    """An env with background traffic after 4 steps of keep/keep, and its window matched by vehicle id."""
    env = CrashImminentEnv(config=config)
    obs, _ = env.reset(seed=seed)
    hist = ObservationWindow(5)
    hist.reset(obs, env.observed_ids)
    for _ in range(4):
        obs, *_ = env.step(KEEP)
        hist.push(obs, env.observed_ids)
    return env, hist


def test_known_hdv_rows_follow_the_observed_vehicles_and_outlive_a_cav_crash():
    """With HDVs out of sensor range the rows are the observed ones, in the window's order; a
    future in which the kept-on CAV would crash goes on (nothing collides with it)."""
    env, hist = traffic_after_4_steps({"family": "side_left", "traffic_vehicles": 6, "sensor_range_m": 30.0}, seed=1)
    ids = list(env.observed_ids[1:])
    assert 0 < len(ids) < len(env.road.vehicles) - 1  # some are out of range
    f_cav, f_hdv = fresh_pair(5)
    dyn = KnownHdvDynamics(f_cav, f_hdv, env.scenario, np.random.default_rng(0))
    dyn.prepare(Scene.observe(env, hist.array()))
    horizon = 60  # side_left under keep/keep crashes well within 3 s
    future = dyn.hdv_future(horizon)  # (1, M, H, 6)
    sim = copy.deepcopy(env)
    crashed = False
    for k in range(horizon):
        *_, terminated, _, _ = sim.step(KEEP)
        crashed |= terminated
    assert crashed  # the real CAV would have crashed under keep/keep
    assert future.shape == (1, len(ids), horizon, 6)
    assert not np.allclose(future[0, :, -1], sim.state_matrix()[ids, :6])  # the HDV it hit did not brake
    ghost = copy.deepcopy(env)
    ghost.vehicle.collidable = False
    for _ in range(horizon):
        ghost.step(KEEP)
    np.testing.assert_allclose(future[0, :, -1], ghost.state_matrix()[ids, :6], rtol=0, atol=1e-9)


def test_reactive_known_hdv_knows_the_future_only_once_the_error_shows():
    """`reactive`: f_HDV's prediction while no errant driver moves laterally or brakes hard,
    the true future from the step the error is visible on."""
    env, hist = env_after(0, family="side_left", seed=0)
    f_cav, f_hdv = fresh_pair(5)
    learned_dyn = LearnedDynamics(f_cav, f_hdv, env.scenario, np.random.default_rng(0))
    seen = []
    for _ in range(60):
        scene = Scene.observe(env, hist.array())
        dyn = KnownHdvDynamics(f_cav, f_hdv, env.scenario, np.random.default_rng(0), reactive=True)
        dyn.prepare(scene)
        learned_dyn.prepare(scene)
        truth = KnownHdvDynamics(f_cav, f_hdv, env.scenario, np.random.default_rng(0))
        truth.prepare(scene)
        expected = truth.hdv_future(H) if error_visible(env) else learned_dyn.hdv_future(H)
        np.testing.assert_array_equal(dyn.hdv_future(H), expected)
        seen.append(error_visible(env))
        obs, *_ = env.step(KEEP)
        hist.push(obs)
    assert not seen[0] and any(seen)  # both sides of the onset were checked


def test_known_roles_read_those_drivers_true_futures_and_predict_the_others():
    """`known_roles`: the HDV rows of those roles are the true futures, the others f_HDV's, in
    KnownHdvDynamics and KnownDynamics alike; before an error shows, `reactive` predicts all."""
    env, hist = traffic_after_4_steps({"family": "side_left", "traffic_vehicles": 4}, seed=4)
    scene = Scene.observe(env, hist.array())
    roles = [env.road.vehicles[i].role for i in env.observed_ids[1:]]
    known = np.array([r in ("at_fault", "traffic") for r in roles])
    assert known.any() and (~known).any() and "at_fault" in roles and "traffic" in roles
    f_cav, f_hdv = fresh_pair(5)
    rng = np.random.default_rng(0)
    truth, learned_dyn = KnownHdvDynamics(f_cav, f_hdv, env.scenario, rng), LearnedDynamics(f_cav, f_hdv, env.scenario, rng)
    some = [KnownHdvDynamics(f_cav, f_hdv, env.scenario, rng, known_roles=["at_fault", "traffic"]),
            KnownDynamics(f_hdv, env.scenario, rng, known_roles=["traffic", "at_fault"])]  # fmt: skip
    for dyn in (truth, learned_dyn, *some):
        dyn.prepare(scene)
    true_rows, learned_rows = truth.hdv_future(H), learned_dyn.hdv_future(H)  # (1, M, H, 6)
    assert not np.allclose(true_rows[:, ~known], learned_rows[:, ~known])  # the two sources differ where it matters
    for dyn in some:
        np.testing.assert_array_equal(dyn.hdv_future(H)[:, known], true_rows[:, known])
        np.testing.assert_array_equal(dyn.hdv_future(H)[:, ~known], learned_rows[:, ~known])
        np.testing.assert_array_equal(dyn.rollout(np.array([[2, 2, 5, 5]])).states[0, 0, :, 1:], np.swapaxes(dyn.hdv_future(H)[0], 0, 1))
    early = KnownHdvDynamics(f_cav, f_hdv, env.scenario, rng, reactive=True, known_roles=["at_fault"])
    early.prepare(scene)
    assert not error_visible(env)
    np.testing.assert_array_equal(early.hdv_future(H), learned_rows)


def test_known_dynamics_is_the_cavs_true_motion_beside_the_hdvs_true_future():
    """KnownDynamics: the CAV rows as KnownEgoDynamics rolls them out, the HDV rows as
    KnownHdvDynamics reads them (and, `reactive` before any error shows, f_HDV's)."""
    env, hist = env_after(6, seed=2, actions=[KEEP, 5, 5, 1, 0, KEEP])
    f_cav, f_hdv = fresh_pair(5)
    scene = Scene.observe(env, hist.array())
    actions = np.array([[2, 2, 5, 5, 4, 4], [0, 3, 3, 1, 1, 0]])
    rng = np.random.default_rng(0)
    both, ego, hdvs, learned_dyn = (KnownDynamics(f_hdv, env.scenario, rng), KnownEgoDynamics(f_hdv, env.scenario, rng),
                                    KnownHdvDynamics(f_cav, f_hdv, env.scenario, rng), LearnedDynamics(f_cav, f_hdv, env.scenario, rng))
    for dyn in (both, ego, hdvs, learned_dyn):
        dyn.prepare(scene)
    out = both.rollout(actions).states
    np.testing.assert_array_equal(out[..., 0, :], ego.rollout(actions).states[..., 0, :])
    np.testing.assert_array_equal(out[..., 1:, :], hdvs.rollout(actions).states[..., 1:, :])
    assert not np.allclose(out[..., 1:, :], learned_dyn.rollout(actions).states[..., 1:, :])
    early = KnownDynamics(f_hdv, env.scenario, rng, reactive=True)
    early.prepare(scene)
    assert not error_visible(env)  # six steps in: no error yet
    np.testing.assert_array_equal(early.rollout(actions).states[..., 1:, :], learned_dyn.rollout(actions).states[..., 1:, :])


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
