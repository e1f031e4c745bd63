"""The physics: every vehicle's acceleration, measured from its recorded motion, stays inside
the friction circle; actuators respect their limits; our single track agrees with CommonRoad's
reference model."""

import dataclasses
import math

import numpy as np
import pytest

from pipeline.sim import ConfigError, CrashImminentEnv, ScenarioConfig
from pipeline.sim.dynamics import G_MPS2, SingleTrack, VehicleParams
from pipeline.sim.env import DT_S
from pipeline.sim.families import stochastic_families
from pipeline.sim.manoeuvres import compare, reference_car

TOLERANCE = 0.01  # relative slack on mu * g * dt for the integration error of the finite differences


def _pattern(name: str, rng: np.random.Generator):
    """Action at step t for a named action sequence."""
    if name == "random":
        return lambda t: int(rng.integers(9))
    if name.startswith("held_"):  # held extremes: a pedal and full lock, every step
        return lambda t, a=int(name[5:]): a
    if name == "alternating_lock":  # full left lock, then full right lock, and so on
        return lambda t: 3 if (t // 20) % 2 == 0 else 5
    if name == "alternating_lock_braking":
        return lambda t: 0 if (t // 20) % 2 == 0 else 2
    raise ValueError(name)


def _velocity_changes(env: CrashImminentEnv, policy, seed: int) -> np.ndarray:
    """|v_k - v_(k-1)| [m/s] per step and vehicle, from the observation's velocities (finite
    differences of recorded positions; the true state, rows by vehicle id), up to the step before
    any collision (a collision displaces vehicles by highway-env's impact response, not by their
    tyres)."""
    env.reset(seed=seed)
    velocities = [env.state_matrix()[:, 2:4]]
    t = 0
    while True:
        _, _, terminated, truncated, _ = env.step(policy(t))
        t += 1
        if any(v.crashed for v in env.road.vehicles):
            break
        velocities.append(env.state_matrix()[:, 2:4])
        if terminated or truncated:
            break
    velocities = np.array(velocities)  # (T, 4, 2)
    return np.linalg.norm(np.diff(velocities, axis=0), axis=-1)


PATTERNS = ["random", "held_0", "held_2", "held_6", "held_8", "alternating_lock", "alternating_lock_braking"]


@pytest.mark.parametrize("speed", [15, 20, 25])
@pytest.mark.parametrize("pattern", PATTERNS)
def test_no_step_changes_any_velocity_by_more_than_mu_g_dt(speed, pattern):
    # the HDVs away (lane change never starts) so that the CAV drives the full 5 s
    env = CrashImminentEnv(config={"family": "side_left", "speed": speed, "side_left": {"lane_change_start_s": 100.0}})
    limit = env.scenario.friction_coefficient * G_MPS2 * DT_S
    rng = np.random.default_rng(speed)
    for seed in range(3):
        changes = _velocity_changes(env, _pattern(pattern, rng), seed)
        assert changes.size > 0
        assert changes.max() <= limit * (1 + TOLERANCE), (seed, changes.max() / DT_S)


@pytest.mark.parametrize("family", list(stochastic_families()))
def test_hdv_behaviours_stay_inside_the_friction_circle(family):
    """The at-fault lane change, the cut-in braking and the follower's braking, with the CAV
    braking hard in front of the follower."""
    env = CrashImminentEnv(config={"family": family, "speed": 25})
    limit = env.scenario.friction_coefficient * G_MPS2 * DT_S
    for seed in range(5):
        changes = _velocity_changes(env, lambda t: 1, seed)  # brake/keep
        assert changes.max() <= limit * (1 + TOLERANCE), (seed, changes.max() / DT_S)


SPIN_EPISODE = dict(seed=75, speed=15.0, actions=[  # a `mixed` lead_brake episode the paper's planner drove into a slow spin
    7, 1, 6, 3, 8, 3, 2, 4, 8, 5, 6, 2, 8, 5, 5, 2, 3, 3, 3, 0, 3, 6, 0, 0, 3, 0, 3, 2, 2, 8, 8, 8, 8, 8, 8, 8, 8, 2, 2, 0,
    2, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 1, 0, 2, 2, 0, 0, 3, 6, 6, 7, 6, 7, 6, 7, 7, 7, 8, 8,
    8, 8, 8, 8, 5, 8, 8, 8, 8, 3])


def test_the_steps_over_mu_g_are_integration_error(monkeypatch):
    """A planner's episode can exceed mu g by a little (here 0.75% at 2.7 m/s in a spin, by the
    kinematic regime): the explicit midpoint's error at its 3 substeps a step. The same actions
    integrated with 10 times as many substeps stay under mu g."""
    from pipeline.sim import dynamics

    peaks, default = {}, dynamics.SUBSTEPS
    for substeps in (default, 10 * default):
        monkeypatch.setattr(dynamics, "SUBSTEPS", substeps)
        env = CrashImminentEnv(config={"family": "mixed", "speed": SPIN_EPISODE["speed"]})
        actions = SPIN_EPISODE["actions"]
        peaks[substeps] = _velocity_changes(env, lambda t: actions[min(t, len(actions) - 1)], SPIN_EPISODE["seed"]).max() / DT_S
    assert peaks[default] > G_MPS2 > peaks[10 * default], peaks


def test_a_wet_road_lowers_the_limit():
    wet = CrashImminentEnv(
        config={"family": "side_left", "speed": 25, "side_left": {"lane_change_start_s": 100.0}, "friction_coefficient": 0.6}
    )
    changes = _velocity_changes(wet, lambda t: 0, seed=0)  # brake and full left lock
    peak_mps2 = changes.max() / DT_S
    assert peak_mps2 <= 0.6 * G_MPS2 * (1 + TOLERANCE)
    assert peak_mps2 > 0.5 * G_MPS2  # the tyres are at their limit, not idle


def _params(**overrides) -> VehicleParams:
    """The scenario's default vehicle (dry road), with `overrides`."""
    return dataclasses.replace(ScenarioConfig().vehicle_params(), **overrides)


def test_steering_follows_its_target_at_the_rate_limit():
    car = SingleTrack(_params(), 0.0, 0.0, 0.0, 20.0)
    car.step(0.25, 0.0, DT_S)
    assert car.delta == pytest.approx(0.4 * DT_S)
    for _ in range(20):
        car.step(0.25, 0.0, DT_S)
    assert car.delta == pytest.approx(0.25)  # reached, then clipped to full lock


def test_brake_builds_up_over_its_build_up_time():
    car = SingleTrack(_params(brake_build_up_s=0.3), 0.0, 0.0, 0.0, 20.0)
    decel = []
    for _ in range(10):
        v0 = car.v
        car.step(0.0, -8.0, DT_S)
        decel.append((v0 - car.v) / DT_S)
    assert decel[0] < 0.25 * 8.0  # the first step brakes with a fraction of the force
    assert car.brake == pytest.approx(8.0)  # full command after 0.3 s
    assert decel[-1] == pytest.approx(8.0 * car.p.translational_mass_share, rel=1e-3)
    assert all(b >= a - 1e-9 for a, b in zip(decel, decel[1:]))  # monotone build-up


def test_throttle_is_limited_and_builds_up():
    car = SingleTrack(_params(max_accel_mps2=3.0, throttle_build_up_s=0.5), 0.0, 0.0, 0.0, 20.0)
    for _ in range(20):
        car.step(0.0, 10.0, DT_S)
    assert car.drive == pytest.approx(3.0)
    v0 = car.v
    car.step(0.0, 10.0, DT_S)
    assert (car.v - v0) / DT_S == pytest.approx(3.0 * car.p.translational_mass_share, rel=1e-3)


@pytest.mark.parametrize("brake_front_share", [None, 0.66])
def test_the_straight_running_path_is_the_dynamic_model_to_the_bit(brake_front_share):
    # `_integrate_straight` (no wheel angle, side slip or yaw rate) is a shortcut of
    # `_integrate_dynamic`: the same x, y, psi and v, exactly, and still straight afterwards
    params = dataclasses.replace(ScenarioConfig().vehicle_params(), brake_front_share=brake_front_share)
    rng = np.random.default_rng(5)
    h = DT_S / 3
    for case in range(2000):
        y = float(rng.choice([0.0, 4.0, rng.uniform(-1, 9)]))
        psi = float(rng.choice([0.0, -0.0, rng.normal(0, 0.05)]))
        accel = float(rng.choice([0.0, -0.0, rng.uniform(-12, 5), -9.81, 3.0]))
        fast, full = (SingleTrack(params, rng.uniform(-50, 50), y, psi, rng.uniform(3.0, 40.0)) for _ in range(2))
        full.x, full.y, full.v = fast.x, fast.y, fast.v
        fast._integrate_straight(h, accel)
        full._integrate_dynamic(h, 0.0, accel)
        assert (fast.x, fast.y, fast.psi, fast.v) == (full.x, full.y, full.psi, full.v), case
        assert full.beta == full.r == 0.0 == fast.beta == fast.r, case


def test_lateral_motion_builds_up_through_yaw_and_slip():
    """A full-lock step from straight running does not turn the velocity vector instantly."""
    car = SingleTrack(_params(steering_rate_radps=100.0), 0.0, 0.0, 0.0, 20.0)
    car.step(0.25, 0.0, DT_S)  # the wheel is at full lock within this step
    vx, vy = car.velocity
    assert abs(math.atan2(vy, vx)) < 0.02  # [rad] course after 50 ms, against 0.12 kinematic slip
    assert math.hypot(vx - 20.0, vy) <= G_MPS2 * DT_S * (1 + TOLERANCE)


@pytest.mark.parametrize(
    "key, value",
    [
        ("friction_coefficient", 0.0),
        ("friction_coefficient", float("nan")),
        ("steering_rate_radps", -0.4),
        ("steering_rate_radps", float("inf")),
        ("brake_build_up_s", 0.0),
        ("throttle_build_up_s", float("nan")),
        ("throttle_level", float("nan")),
    ],
)
def test_physics_keys_are_validated(key, value):
    with pytest.raises(ConfigError, match=key):
        CrashImminentEnv(config={key: value})


def test_agrees_with_commonroad_single_track_drift_model_in_a_lane_change():
    """Same inputs through ours and `vehicle_dynamics_std` (BMW 320i, its own tyre: mu 1.05
    lateral, 1.17 longitudinal, fixed 66/34 brake split) at 20 m/s."""
    result = compare(reference_car(), "lane_change", 20.0)
    assert result["error_2s_m"] < 0.3
    assert result["peak_accel_ours_mps2"] == pytest.approx(result["peak_accel_reference_mps2"], rel=0.05)
    assert result["peak_accel_reference_mps2"] > 8.0  # a manoeuvre near the tyres' limit, not a trivial one
