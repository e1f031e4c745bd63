"""The stable handling envelope: how far a plan's commands ask the tyres for more than they have.

Hard braking with the wheel turned at 20-25 m/s saturates the tyres: the car yaws away from its
course (side slip up to 1 rad) and its rotated footprint reaches the road edge or the follower.
Neither the learned states (x, y, vx, vy, ax, ay) nor the TTC cost can see it: the CoG keeps its
course while the body turns.

So the commands themselves are checked, as the friction-circle envelope of vehicle MPC does
(Brown, Funke, Erlien & Gerdes 2017, "Safe driving envelopes for path tracking in autonomous
vehicles"; Beal & Gerdes 2013): at each step of a plan, the commanded longitudinal acceleration
(`pipeline.sim.actions.actuator_targets`) and the lateral acceleration that the commanded
front-wheel angle asks for in steady state at the predicted speed v (the kinematic single
track: v^2 tan(delta) / wheelbase, an over-estimate since the car understeers) are combined,
and what exceeds `margin * mu * g` is the excess [m/s^2]. The longitudinal part counts up to that
limit only: the simulator's brakes act through an ideal ABS, which clips each axle's force to its
friction, so braking straight at full pedal on a wet road decelerates at mu g and does not yaw
the car; what the tyres cannot give is the lateral demand on top. mu is the scenario's
`friction_coefficient`: the planner is assumed to know the road's friction.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.actions import actuator_targets
from pipeline.sim.dynamics import G_MPS2


def demand_excess(controls: np.ndarray, speed: np.ndarray, scenario, margin: float) -> np.ndarray:
    """Excess [m/s^2] of the commanded acceleration over `margin * mu * g`, >= 0.

    controls: (B, H, 3) (throttle, wheel, brake) after each action (`action_controls`);
    speed: (..., B, H) predicted speed [m/s] at each step. Returns speed's shape."""
    wheel_angle, longitudinal = actuator_targets(controls[..., 0], controls[..., 1], controls[..., 2], scenario)
    lateral = speed**2 * np.tan(wheel_angle) / scenario.vehicle_params().wheelbase_m
    limit = margin * scenario.friction_coefficient * G_MPS2
    return np.maximum(np.hypot(np.minimum(np.abs(longitudinal), limit), lateral) - limit, 0.0)
