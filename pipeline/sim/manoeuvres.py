"""Standard driving manoeuvres, driven through our single-track model and through CommonRoad's
reference single-track drift model (`vehiclemodels.vehicle_dynamics_std`, BMW 320i) with the
same inputs, so that `benchmarks/vehicle_dynamics.py` and the tests can compare them.

A manoeuvre is a list of per-step (front-wheel angle target [rad], acceleration target
[m/s^2]) at the simulator's 20 Hz, produced with the paper's action logic (the wheel moves 0.1
per left/right action; a brake action commands full braking). Both models see the same
actuator limits: our model ramps its own actuators; the reference is fed the identical ramps
(same `_ramp` logic, at its 1 ms step) as steering velocity and acceleration inputs.

`vehiclemodels` is a dev dependency (`pip install -e .[dev]`); it is imported only when the
reference is run.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pipeline.sim.config import ScenarioConfig
from pipeline.sim.dynamics import BMW_320I, SingleTrack, VehicleParams, _ramp

DT_S = 0.05  # [s] simulator step (20 Hz)
REFERENCE_DT_S = 0.001  # [s] RK4 step for the reference (its wheel-spin states are stiff)
MANOEUVRE_S = 2.0  # [s]
MANOEUVRES = ("full_braking", "step_steer", "lane_change", "braking_in_turn", "braking_in_turn_moderate")


def _wheel_path(moves: list[tuple[int, int]], steps: int) -> list[float]:
    """Wheel position per step from (step, +1/-1) left/right actions of 0.1 (held otherwise)."""
    by_step = dict(moves)
    wheel, out = 0.0, []
    for k in range(steps):
        wheel = min(max(round(wheel + 0.1 * by_step.get(k, 0), 10), -1.0), 1.0)
        out.append(wheel)
    return out


def manoeuvre(name: str, max_steering_rad: float, max_decel_mps2: float) -> list[tuple[float, float]]:
    """Per-step (steering target [rad], acceleration target [m/s^2]) of a named manoeuvre."""
    steps = int(round(MANOEUVRE_S / DT_S))
    if name == "full_braking":  # brake/keep for 2 s
        wheel, accel = [0.0] * steps, [-max_decel_mps2] * steps
    elif name == "step_steer":  # keep/right five times (wheel to 0.5), then hold
        wheel, accel = _wheel_path([(k, 1) for k in range(5)], steps), [0.0] * steps
    elif name == "lane_change":  # sine-with-dwell-like: wheel to +0.5, hold, to -0.5, hold, back to 0
        moves = [(k, 1) for k in range(5)] + [(k, -1) for k in range(10, 20)] + [(k, 1) for k in range(25, 30)]
        wheel, accel = _wheel_path(moves, steps), [0.0] * steps
    elif name == "braking_in_turn":  # wheel to 0.3, then full braking from 0.5 s on
        wheel = _wheel_path([(k, 1) for k in range(3)], steps)
        accel = [0.0 if k < 10 else -max_decel_mps2 for k in range(steps)]
    elif name == "braking_in_turn_moderate":  # wheel to 0.1, then half braking (brake_level 0.5) from 0.5 s on
        wheel = _wheel_path([(0, 1)], steps)
        accel = [0.0 if k < 10 else -0.5 * max_decel_mps2 for k in range(steps)]
    else:
        raise ValueError(f"unknown manoeuvre {name!r}; one of {MANOEUVRES}")
    return [(w * max_steering_rad, a) for w, a in zip(wheel, accel)]


def run_ours(params: VehicleParams, inputs: list[tuple[float, float]], speed_mps: float) -> np.ndarray:
    """(steps + 1, 2) CoG positions [m] of our model at 20 Hz, starting at the origin along x."""
    car = SingleTrack(params, 0.0, 0.0, 0.0, speed_mps)
    out = [(car.x, car.y)]
    for steering, accel in inputs:
        car.step(steering, accel, DT_S)
        out.append((car.x, car.y))
    return np.array(out)


def run_reference(params: VehicleParams, inputs: list[tuple[float, float]], speed_mps: float) -> np.ndarray:
    """(steps + 1, 2) CoG positions [m] of CommonRoad's STD model (BMW 320i) at 20 Hz.

    Inputs are the same targets, turned into CommonRoad's (steering velocity, acceleration)
    by the same actuator rate limits as our model, at the reference's 1 ms RK4 step.
    """
    from vehiclemodels.init_std import init_std
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
    from vehiclemodels.vehicle_dynamics_std import vehicle_dynamics_std

    p = parameters_vehicle2()
    p.steering.v_max = params.steering_rate_radps
    p.steering.v_min = -params.steering_rate_radps
    x = np.array(init_std([0.0, 0.0, 0.0, speed_mps, 0.0, 0.0, 0.0], p), dtype=float)
    h = REFERENCE_DT_S
    per_step = int(round(DT_S / h))
    drive = brake = 0.0
    out = [(x[0], x[1])]
    for steering_target, accel_target in inputs:
        steering_target = min(max(steering_target, -params.max_steering_rad), params.max_steering_rad)
        for _ in range(per_step):
            steering_rate = (_ramp(x[2], steering_target, params.steering_rate_radps * h) - x[2]) / h
            drive = _ramp(drive, min(max(accel_target, 0.0), params.max_accel_mps2),
                          params.max_accel_mps2 / params.throttle_build_up_s * h)
            brake = _ramp(brake, min(max(-accel_target, 0.0), params.max_decel_mps2),
                          params.max_decel_mps2 / params.brake_build_up_s * h)
            u = [steering_rate, drive - brake]
            x = _rk4(vehicle_dynamics_std, x, u, p, h)
        out.append((x[0], x[1]))
    return np.array(out)


def _rk4(f, x: np.ndarray, u: list[float], p, h: float) -> np.ndarray:
    k1 = np.asarray(f(list(x), u, p))
    k2 = np.asarray(f(list(x + 0.5 * h * k1), u, p))
    k3 = np.asarray(f(list(x + 0.5 * h * k2), u, p))
    k4 = np.asarray(f(list(x + h * k3), u, p))
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def peak_accel_mps2(positions: np.ndarray, dt_s: float = DT_S) -> float:
    """Largest combined acceleration [m/s^2] from recorded positions (second differences)."""
    accel = np.diff(positions, n=2, axis=0) / dt_s**2
    return float(np.max(np.hypot(accel[:, 0], accel[:, 1]))) if len(accel) else 0.0


def compare(params: VehicleParams, name: str, speed_mps: float) -> dict:
    """Position errors [m] at 1 s and 2 s and peak accelerations [m/s^2] of both models."""
    inputs = manoeuvre(name, params.max_steering_rad, params.max_decel_mps2)
    ours = run_ours(params, inputs, speed_mps)
    ref = run_reference(params, inputs, speed_mps)
    k1, k2 = int(round(1.0 / DT_S)), int(round(MANOEUVRE_S / DT_S))
    return {
        "manoeuvre": name,
        "speed_mps": speed_mps,
        "error_1s_m": float(math.dist(ours[k1], ref[k1])),
        "error_2s_m": float(math.dist(ours[k2], ref[k2])),
        "peak_accel_ours_mps2": peak_accel_mps2(ours),
        "peak_accel_reference_mps2": peak_accel_mps2(ref),
    }


def reference_car() -> VehicleParams:
    """Our model with the reference car's tyre and brake split, the scenario's actuators."""
    return dataclasses.replace(
        ScenarioConfig().vehicle_params(),
        friction_coefficient=1.0489,  # p_dy1
        longitudinal_friction_ratio=BMW_320I["longitudinal_friction_ratio"],
        brake_front_share=BMW_320I["brake_front_share"],
    )
