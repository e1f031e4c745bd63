"""The stable handling envelope: the excess of commanded over available acceleration, that it
marks the commands that spin the car in the simulator, and the objective's charge for it."""

import numpy as np
import pytest

from pipeline.planning.dynamics import Rollout, Scene
from pipeline.planning.envelope import demand_excess
from pipeline.sim.actions import KEEP, ControlState, actuator_targets, apply_action
from pipeline.sim.config import ScenarioConfig
from pipeline.sim.dynamics import G_MPS2, SingleTrack
from pipeline.sim.env import DT_S
from tests.planning.helpers import H, env_after, ttc_objective

SC = ScenarioConfig()


def controls(throttle=0.0, wheel=0.0, brake=0.0, steps=1):
    return np.tile([throttle, wheel, brake], (1, steps, 1)).astype(float)


def test_excess_by_hand():
    wheelbase = SC.vehicle_params().wheelbase_m
    # full braking straight: 8 m/s^2, inside the circle
    assert demand_excess(controls(brake=1.0), np.array([[25.0]]), SC, 1.0)[0, 0] == 0.0
    # wheel 0.2 at 25 m/s, pedals off: v^2 tan(delta) / L beyond mu g
    lateral = 25.0**2 * np.tan(0.2 * SC.max_steering_rad) / wheelbase
    assert demand_excess(controls(wheel=0.2), np.array([[25.0]]), SC, 1.0)[0, 0] == pytest.approx(lateral - G_MPS2)
    # the same wheel to the left, braking too: combined in the circle
    both = demand_excess(controls(wheel=-0.2, brake=1.0), np.array([[25.0]]), SC, 1.0)[0, 0]
    assert both == pytest.approx(np.hypot(SC.max_decel_mps2, lateral) - G_MPS2)
    # a smaller margin: less room for the wheel; braking straight counts only up to the limit (ABS)
    assert demand_excess(controls(brake=1.0), np.array([[25.0]]), SC, 0.5)[0, 0] == 0.0
    assert demand_excess(controls(wheel=0.2, brake=1.0), np.array([[25.0]]), SC, 0.5)[0, 0] == pytest.approx(
        np.hypot(0.5 * G_MPS2, lateral) - 0.5 * G_MPS2
    )
    # a wet road: full braking (8 m/s^2 asked, mu g = 5.9 given) is free straight, charged with the wheel turned
    wet = ScenarioConfig(friction_coefficient=0.6)
    assert demand_excess(controls(brake=1.0), np.array([[25.0]]), wet, 1.0)[0, 0] == 0.0
    small = 0.3 * G_MPS2 * wheelbase / 25.0**2  # a wheel angle asking for 0.3 g at 25 m/s
    wheel = np.arctan(small) / SC.max_steering_rad
    assert demand_excess(controls(wheel=wheel), np.array([[25.0]]), wet, 1.0)[0, 0] == 0.0
    assert demand_excess(controls(wheel=wheel, brake=1.0), np.array([[25.0]]), wet, 1.0)[0, 0] == pytest.approx(
        np.hypot(0.6 * G_MPS2, 0.3 * G_MPS2) - 0.6 * G_MPS2
    )
    assert demand_excess(controls(wheel=0.2), np.array([[10.0]]), SC, 1.0)[0, 0] == 0.0
    # particles broadcast: speed (P, B, H)
    assert demand_excess(controls(wheel=0.2, steps=3), np.full((4, 1, 3), 25.0), SC, 1.0).shape == (4, 1, 3)


@pytest.mark.parametrize("mu, wheel, spins", [(1.0, 0.0, False), (1.0, 0.4, True), (0.6, 0.0, False), (0.6, 0.4, True)])
def test_commands_beyond_the_envelope_spin_the_simulated_car(mu, wheel, spins):
    """The simulator's vehicle model (`SingleTrack`, driven as the env drives the CAV): full
    braking with the wheel turned to 0.4 from 25 m/s yaws the car off its course (side slip
    > 0.15 rad within 1.5 s), and the envelope flags those commands; braking straight does
    neither, on a wet road too (where the pedal asks for more than mu g and the ABS gives mu g)."""
    sc = ScenarioConfig(friction_coefficient=mu)
    car = SingleTrack(sc.vehicle_params(), 0.0, 4.0, 0.0, 25.0)
    state = ControlState()
    steps = int(round(10 * wheel))
    beta, flagged, speed = [], [], []
    for action in [2] * steps + [1] * (30 - steps):  # brake + right until the wheel is at `wheel`, then brake
        state = apply_action(state, action, sc)
        car.step(*actuator_targets(*state.as_tuple(), sc), DT_S)
        beta.append(abs(car.beta))
        speed.append(car.v)
        flagged.append(demand_excess(np.array([[state.as_tuple()]]), np.array([[car.v]]), sc, 1.0)[0, 0] > 0)
    assert (max(beta) > 0.15) is spins
    assert any(flagged) is spins
    if not spins:  # at the end, braking straight at the lesser of the brakes' and the road's limit
        assert (speed[-2] - speed[-1]) / DT_S == pytest.approx(min(sc.max_decel_mps2, mu * G_MPS2), rel=0.05)


def test_the_envelope_term_charges_the_excess_per_step_discounted():
    """A stub backend holding every vehicle's state: the plan that turns the wheel at 25 m/s
    pays the envelope term's weight per m/s^2 of excess at each step, discounted; keep/keep pays
    nothing."""
    env, hist = env_after(3)

    class Hold:
        def prepare(self, scene):
            self.base = scene.history[-1, :, :6].copy()
            self.base[1:, 0:2] += [0.0, 40.0]  # the others far away: no TTC cost

        def rollout(self, actions):
            b, h = actions.shape
            states = np.broadcast_to(self.base, (1, b, h, *self.base.shape)).copy()
            states[..., 0, 2:4] = [25.0, 0.0]
            return Rollout.of(states)

    scene = Scene.observe(env, hist.array())
    assert scene.wheel == 0.0 and scene.scenario.friction_coefficient == SC.friction_coefficient
    dyn = Hold()
    dyn.prepare(scene)
    actions = np.array([[KEEP] * H, [5, 5, KEEP, KEEP]])  # keep; right, right, then hold the wheel at 0.2
    envelope = {"envelope": {"_target_": "pipeline.planning.terms.Envelope", "weight": 10.0, "margin": 1.0}}
    base = ttc_objective(discount=0.9).of(dyn, scene)(actions)
    cost = ttc_objective(discount=0.9, terms=envelope).of(dyn, scene)(actions)
    assert cost[0] == pytest.approx(base[0])
    excess = demand_excess(np.array([[[0, 0.1, 0], [0, 0.2, 0], [0, 0.2, 0], [0, 0.2, 0]]], float), np.full((1, H), 25.0), SC, 1.0)[0]
    assert excess[0] == 0.0 and excess[1] > 0  # wheel 0.1 fits, 0.2 does not
    assert cost[1] == pytest.approx(base[1] + 10.0 * excess @ 0.9 ** np.arange(H))
