import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pipeline  # noqa: F401
from pipeline.sim import ENV_ID, KEEP, ROLES, ConfigError, CrashImminentEnv, OBS_FEATURES


def run(env, actions_fn, seed):
    obs, info = env.reset(seed=seed)
    observations = [obs]
    while True:
        obs, reward, terminated, truncated, info = env.step(actions_fn(len(observations)))
        observations.append(obs)
        if terminated or truncated:
            return np.array(observations), info


def test_registered_and_checker_passes():
    env = gymnasium.make(ENV_ID, config={"family": "side_left"})
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and obs.shape == (len(ROLES), len(OBS_FEATURES))
    assert sorted(info["vehicle_ids"]) == [0, 1, 2, 3] and info["vehicle_ids"][0] == 0
    assert env.action_space.n == 9


def test_same_seed_same_episode_and_different_seed_differs():
    env = CrashImminentEnv(config={"family": "mixed"})
    rng_actions = np.random.default_rng(3).integers(9, size=200)
    a, info_a = run(env, lambda t: int(rng_actions[t]), seed=11)
    b, info_b = run(env, lambda t: int(rng_actions[t]), seed=11)
    c, _ = run(env, lambda t: int(rng_actions[t]), seed=12)
    np.testing.assert_array_equal(a, b)
    assert info_a == info_b
    assert a.shape != c.shape or not np.array_equal(a, c)


@pytest.mark.parametrize(
    "config, key",
    [
        ({"spead": 20}, "spead"),
        ({"speed": -1}, "speed"),
        ({"family": "head_on"}, "family"),
        ({"duration": 0}, "duration"),
        ({"throttle_level": 1.5}, "throttle_level"),
        ({"reaction_delay_s": -0.1}, "reaction_delay_s"),
        ({"cut_in": {"brake_mps2": -1}}, r"scenario\.cut_in\.brake_mps2"),
        ({"side_left": {"lead_ahead_m": 2}}, r"scenario\.side_left\.lead_ahead_m"),
        ({"cut_in": {"brake": 1}}, r"cut_in\.brake\b"),
        ({"friction_coefficient": 100}, r"^scenario\.friction_coefficient: must be at most 1\.5"),
        ({"speed": 100000}, r"^scenario\.speed: must be at most 70 m/s"),
        ({"speed_noise": 1000}, r"^scenario\.speed_noise: must lie in \[0, 10\] m/s"),  # would get round the speed bound
        ({"lane_width_m": 1000}, r"^scenario\.lane_width_m: must lie in \[2\.5, 6\] m"),
        ({"max_accel_mps2": 1000}, r"^scenario\.max_accel_mps2: must be at most 15"),
        ({"max_steering_rad": 100}, r"^scenario\.max_steering_rad: must be at most 1 rad"),
        ({"steering_rate_radps": 1000}, r"^scenario\.steering_rate_radps: must be at most 10 rad/s"),
    ],
)
def test_bad_config_names_the_key(config, key):
    with pytest.raises(ConfigError, match=key):
        gymnasium.make(ENV_ID, config=config)


def test_reset_options_config_is_validated():
    env = CrashImminentEnv()
    with pytest.raises(ConfigError, match="lane_width_m"):
        env.reset(seed=0, options={"config": {"lane_width_m": -4}})


def test_initial_layout_matches_the_paper_figure():
    paper = {"lead_speed_delta_mps": -2.0, "at_fault_ahead_m": 1.0}  # fixed, not the default ranges
    env = CrashImminentEnv(config={"family": "side_left", "speed_noise": 0.0, "speed": 20, "side_left": paper})
    obs, info = env.reset(seed=0)
    truth = env.state_matrix()  # rows by vehicle id: ROLES
    cav, at_fault, lead, follower = truth
    w = env.scenario.lane_width_m
    assert cav[1] == pytest.approx(w) and follower[1] == pytest.approx(w)  # CAV and follower: middle lane
    assert at_fault[1] == pytest.approx(0.0) and lead[1] == pytest.approx(0.0)  # left lane
    assert follower[0] < cav[0] < at_fault[0] < lead[0]
    assert lead[2] < at_fault[2]  # the slower lead is why it overtakes
    assert np.allclose(truth[:, 2], [20, 20, 18, 20])
    # the observation: the CAV, then every HDV in sensor range nearest first, named in info
    assert info["roles"] == ("cav", "at_fault", "follower", "lead") and info["vehicle_ids"] == (0, 1, 3, 2)
    np.testing.assert_array_equal(obs, truth[list(info["vehicle_ids"])])


def test_side_right_and_cut_in_sides():
    w = CrashImminentEnv().scenario.lane_width_m
    def at_fault_y(family, seed):
        env = CrashImminentEnv(config={"family": family})
        env.reset(seed=seed)
        return float(env.state_matrix()[ROLES.index("at_fault"), 1])

    assert at_fault_y("side_right", 0) == pytest.approx(2 * w)
    assert {at_fault_y("cut_in", s) for s in range(20)} == {0.0, 2 * w}


def test_observation_is_finite_differences():
    env = CrashImminentEnv(config={"family": "cut_in"})
    env.reset(seed=0)
    env.step(KEEP)
    obs1 = env.state_matrix()
    env.step(KEEP)
    obs2 = env.state_matrix()
    dt = 0.05
    np.testing.assert_allclose(obs2[:, 2:4], (obs2[:, 0:2] - obs1[:, 0:2]) / dt)
    np.testing.assert_allclose(obs2[:, 4:6], (obs2[:, 2:4] - obs1[:, 2:4]) / dt)
    assert np.all(obs2[1:, 6:] == 0)  # HDVs have no control columns


def test_brake_slows_gas_speeds_up_steering_moves_laterally():
    def final(action, steps=10):
        env = CrashImminentEnv(config={"family": "side_left", "speed_noise": 0.0, "duration": 5})
        env.reset(seed=0)
        for _ in range(steps):
            obs, *_ = env.step(action)
        return obs[0]

    keep, brake, gas = final(4), final(1), final(7)
    assert brake[2] < keep[2] < gas[2]
    assert final(3, steps=6)[1] < keep[1] < final(5, steps=6)[1]  # left is -y, right is +y


def test_leaving_the_road_is_a_road_edge_crash():
    env = CrashImminentEnv(config={"family": "side_right"})
    _, info = run(env, lambda t: 3, seed=0)  # steer left until something happens
    assert info["collision"] == "road_edge"
    assert info["crashed"]


def test_success_when_the_hdvs_are_out_of_the_way():
    env = CrashImminentEnv(config={"family": "side_left", "side_left": {"lane_change_start_s": 100.0}, "speed_noise": 0.0})
    obs, info = run(env, lambda t: KEEP, seed=0)
    assert info["success"] and info["collision"] is None
    assert info["time_s"] == pytest.approx(5.0)
    assert len(obs) == 101


def test_render_rgb_array_offscreen_with_role_colours():
    env = gymnasium.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    pixels = frame.reshape(-1, 3)
    for colour in [(220, 30, 30), (240, 200, 20), (140, 140, 140), (40, 90, 220)]:
        assert np.any(np.all(np.abs(pixels.astype(int) - colour) < 12, axis=1)), colour
    env.close()


def test_sensor_noise_statistics_and_the_truth_is_untouched():
    """Gaussian noise of the configured std on HDV x, y (m) and vx, vy (m/s), mean ~0, fresh
    every step; the CAV's row is exact; the simulated (true) states are those of a noise-free
    run, so success and collisions do not depend on the noise."""
    noisy = CrashImminentEnv(config={"family": "side_left", "sensor_noise_pos_m": 0.2, "sensor_noise_vel_mps": 0.5})
    clean = CrashImminentEnv(config={"family": "side_left"})
    errors = []
    for seed in range(20):
        obs, _ = noisy.reset(seed=seed)
        clean.reset(seed=seed)
        for _ in range(30):
            np.testing.assert_array_equal(noisy.state_matrix(), clean.state_matrix())
            errors.append(obs - noisy.state_matrix()[list(noisy.observed_ids)])
            obs, _, terminated, _, info = noisy.step(KEEP)
            _, _, _, _, info_clean = clean.step(KEEP)
            assert info["collision"] == info_clean["collision"]
            if terminated:
                break
    e = np.array(errors)  # (N, 4, 9)
    assert np.all(e[:, 0] == 0) and np.all(e[:, :, 4:] == 0)
    pos, vel = e[:, 1:, 0:2].ravel(), e[:, 1:, 2:4].ravel()
    assert len(pos) > 2000
    assert abs(pos.mean()) < 0.02 and pos.std() == pytest.approx(0.2, rel=0.08)
    assert abs(vel.mean()) < 0.05 and vel.std() == pytest.approx(0.5, rel=0.08)
    with pytest.raises(ConfigError, match=r"^scenario\.sensor_noise_pos_m: must be >= 0"):
        CrashImminentEnv(config={"sensor_noise_pos_m": -0.1})


def test_x_lanes_give_highway_envs_lane_coordinates_exactly():
    # XLane's subtraction against StraightLane's dot products, and on_lane / after_end with them
    import numpy as np
    from highway_env.road.lane import StraightLane

    from pipeline.sim.road import XLane

    rng = np.random.default_rng(2)
    for start_x, y in [(-100.0, 0.0), (-100.0, 4.0), (0.0, 8.0), (-37.5, 3.5)]:
        ours, theirs = XLane([start_x, y], [start_x + 900.0, y], width=4.0), StraightLane([start_x, y], [start_x + 900.0, y], width=4.0)
        for _ in range(500):
            position = np.array([rng.uniform(start_x - 20, start_x + 950), y + rng.choice([0.0, rng.uniform(-4, 4)])])
            assert ours.local_coordinates(position) == theirs.local_coordinates(position)
            assert bool(ours.on_lane(position)) == bool(theirs.on_lane(position))
            assert ours.after_end(position) == theirs.after_end(position)
    with pytest.raises(ValueError, match="along \\+x"):
        XLane([0.0, 0.0], [10.0, 1.0], width=4.0)
