"""The paper's discrete action space and its transfer logic to pedal/steering commands.

`action = 3 * longitudinal + lateral`, with longitudinal 0 brake, 1 keep, 2 gas and lateral
0 left, 1 keep, 2 right; so action 4 is keep/keep. Gas and brake are exclusive (a `keep`
releases both pedals); the steering wheel position persists in [-1, 1] and a left/right
action moves it by `steering_step`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_ACTIONS = 9
KEEP = 4  # keep/keep
BRAKE, HOLD, GAS = 0, 1, 2  # longitudinal
LEFT, STRAIGHT, RIGHT = 0, 1, 2  # lateral


def decompose(action: int) -> tuple[int, int]:
    """(longitudinal, lateral) of an action in [0, 9)."""
    return divmod(int(action), 3)


@dataclass(frozen=True)
class ControlState:
    """The CAV's control commands after an action: pedals in [0, 1], wheel in [-1, 1]."""

    throttle: float = 0.0
    steering: float = 0.0
    brake: float = 0.0

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.throttle, self.steering, self.brake)


def apply_action(state: ControlState, action: int, cfg) -> ControlState:
    """Control commands after `action`, given the previous ones (for the persistent wheel).

    `cfg` provides `throttle_level`, `brake_level` and `steering_step`.
    """
    longitudinal, lateral = decompose(action)
    throttle = cfg.throttle_level if longitudinal == GAS else 0.0
    brake = cfg.brake_level if longitudinal == BRAKE else 0.0
    steering = state.steering + (lateral - 1) * cfg.steering_step
    steering = float(np.clip(round(steering, 10), -1.0, 1.0))
    return ControlState(throttle=throttle, steering=steering, brake=brake)


def actuator_targets(throttle, steering, brake, cfg):
    """What the CAV's actuators are asked for under the commands (floats, or arrays of one
    shape): (front-wheel angle [rad], longitudinal acceleration [m/s^2]) = (wheel x
    `max_steering_rad`, throttle x `max_accel_mps2` - brake x `max_decel_mps2`). They then ramp
    at their rate limits and the tyres deliver what friction allows. `cfg` provides the three
    limits (the scenario). Plain arithmetic: the env calls it every step."""
    return steering * cfg.max_steering_rad, throttle * cfg.max_accel_mps2 - brake * cfg.max_decel_mps2


def action_controls(actions: np.ndarray, steering0: np.ndarray, cfg) -> np.ndarray:
    """Vectorised transfer logic for batches of action sequences.

    actions: (B, H) ints in [0, 9); steering0: (B,) or scalar wheel position before the
    sequence. Returns (B, H, 3) float64 of (throttle, steering, brake) after each action.
    """
    actions = np.asarray(actions)
    longitudinal, lateral = np.divmod(actions, 3)
    throttle = np.where(longitudinal == GAS, cfg.throttle_level, 0.0)
    brake = np.where(longitudinal == BRAKE, cfg.brake_level, 0.0)
    steering = np.empty(actions.shape, dtype=np.float64)
    wheel = np.broadcast_to(np.asarray(steering0, dtype=np.float64), actions.shape[:1]).copy()
    turns = (lateral - 1) * cfg.steering_step
    for t in range(actions.shape[1]):  # the clip makes the wheel path sequential (minimum/maximum: np.clip's bits, faster)
        wheel = np.minimum(np.maximum(wheel + turns[:, t], -1.0), 1.0)
        steering[:, t] = wheel
    return np.stack([throttle, steering, brake], axis=-1)
