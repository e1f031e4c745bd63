"""UN R157's C&C driver (`planner=cc_driver`): what it perceives in each of the regulation's tests,
when it brakes after that, and its AEB."""

import pytest

from pipeline.config import validate
from pipeline.planning.cc_driver import R157CCDriverAgent
from pipeline.planning.human_reference import CCDriverAgent
from pipeline.sim.actions import BRAKE, decompose
from pipeline.sim.env import DT_S, CrashImminentEnv

ARGS = dict(lateral_threshold_m=0.375, perception_s=0.4, reaction_s=0.75, max_decel_g=0.774, jerk_mps3=12.65, lane_width_m=4.0,
            lead_decel_threshold_mps2=5.0, aeb_ttc_s=1.5, aeb_decel_g=0.85, aeb_jerk_mps3=13.9, aeb_overlap_tolerance_m=0.1)  # fmt: skip


def drive(agent, config, seed=0, steps=None):
    env = CrashImminentEnv(config=config)
    obs, _ = env.reset(seed=seed)
    agent.reset(env, obs)
    brakes, info = [], {}
    for _ in range(steps or env.max_steps):
        action = agent.act(env, obs)
        brakes.append(decompose(action)[0] == BRAKE)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return brakes, info


def first_brake_s(brakes):
    return DT_S * next(i for i, b in enumerate(brakes) if b)


@pytest.mark.parametrize(
    "family, cell, cause",
    [
        ("r157_lead_brake", "v72kph_thw1.6s_a6mps2", "deceleration"),
        ("ncap_ccrb", "v50kph_gap40m_a6mps2", "deceleration"),
        ("r157_cut_out", "v72kph_obst70m_vy1.75mps_left", "cut_out"),
        ("r157_cut_in", "v72kph_dv-30kph_gap40m_vy1.75mps_left", "cut_in"),
    ],
)
def test_it_perceives_each_test_and_brakes_after_perception_and_reaction(family, cell, cause):
    agent = R157CCDriverAgent(**{**ARGS, "aeb_ttc_s": 1e-6})  # AEB out of the way
    brakes, info = drive(agent, {"family": family, family: {"cell": cell}})
    assert agent.cause == cause and agent.triggered_at is not None
    assert agent.triggered_at + 1.15 - 1e-9 <= first_brake_s(brakes) <= agent.triggered_at + 1.15 + 2 * DT_S
    assert info["success"], (family, cell)


def test_a_lead_braking_below_the_threshold_is_not_perceived_but_aeb_brakes_with_no_delay():
    """CCRb's 2 m/s^2 target stays under the 5 m/s^2 perception threshold; the model's AEB brakes
    as soon as the TTC falls below 1.5 s, and avoids the collision."""
    agent = R157CCDriverAgent(**ARGS)
    brakes, info = drive(agent, {"family": "ncap_ccrb", "ncap_ccrb": {"cell": "v90kph_gap40m_a2mps2"}})
    assert agent.triggered_at is None and agent.aeb_at is not None
    assert first_brake_s(brakes) == pytest.approx(agent.aeb_at, abs=DT_S + 1e-9)
    assert info["success"]
    without = R157CCDriverAgent(**{**ARGS, "aeb_ttc_s": 1e-6})
    _, info = drive(without, {"family": "ncap_ccrb", "ncap_ccrb": {"cell": "v90kph_gap40m_a2mps2"}})
    assert without.aeb_at is None and info["collision"] == "at_fault"


def test_on_the_stochastic_cut_in_it_triggers_as_the_cut_in_only_driver_but_by_vehicle_id():
    """Seeds 0 and 1: the same trigger and braking as `CCDriverAgent` (AEB off). Seed 2: the
    observation's nearest-first order swaps the follower and the at-fault car at 0.3 s, and
    `CCDriverAgent`, which keeps start positions by row, compares one car's y with the other's
    start and triggers at 0.35 s, before any car has moved 0.375 m sideways; tracked by id, the
    trigger comes at 0.70 s, when the at-fault car has."""
    for seed in (0, 1):
        old = CCDriverAgent(0.375, 0.4, 0.75, 0.774, 12.65, 4.0)
        new = R157CCDriverAgent(**{**ARGS, "aeb_ttc_s": 1e-6})
        a, _ = drive(old, {"family": "cut_in", "speed": 20.0}, seed=seed)
        b, _ = drive(new, {"family": "cut_in", "speed": 20.0}, seed=seed)
        assert a == b and old.triggered_at == new.triggered_at and new.cause == "cut_in"
    old = CCDriverAgent(0.375, 0.4, 0.75, 0.774, 12.65, 4.0)
    new = R157CCDriverAgent(**{**ARGS, "aeb_ttc_s": 1e-6})
    drive(old, {"family": "cut_in", "speed": 20.0}, seed=2)
    drive(new, {"family": "cut_in", "speed": 20.0}, seed=2)
    assert old.triggered_at == pytest.approx(0.35) and new.triggered_at == pytest.approx(0.70)
    env = CrashImminentEnv(config={"family": "cut_in", "speed": 20.0})
    env.reset(seed=2)
    start = env.state_matrix()[1:, 1].copy()
    moved = []
    for _ in range(14):  # the states the two agents saw up to 0.70 s
        env.step(4)
        moved.append(abs(env.state_matrix()[1:, 1] - start).max())
    assert max(moved[:7]) < 0.375 <= moved[13]


def test_the_planner_config_builds_it_and_checks_its_keys(tiny):
    from pipeline.errors import ConfigError

    app = validate(tiny("plan_eval", "planner=cc_driver"))
    assert app.planner["_target_"] == "pipeline.planning.cc_driver.R157CCDriverAgent" and app.planner["lead_decel_threshold_mps2"] == 5.0
    with pytest.raises(ConfigError, match=r"planner\.aeb_ttc_s"):
        validate(tiny("plan_eval", "planner=cc_driver", "planner.aeb_ttc_s=-1"))
