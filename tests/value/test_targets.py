"""Targets: what each recorded state went on to cost, in the planner's own step costs plus a
discounted crash."""

import numpy as np
import pandas as pd
import pytest

from pipeline.planning.dynamics import Scene
from pipeline.sim.config import ScenarioConfig
from pipeline.value.targets import FAR_M, buffer_targets, discounted_from_next, episode_scene, road_edges_y, step_costs
from tests.planning.helpers import COST, ttc_objective


def rows(episode, steps, collision="", hdv_gap_m=30.0, hdv_missing=()):
    """A straight-road episode: the CAV at 25 m/s, one HDV ahead at 20 m/s (absent at `hdv_missing`)."""
    out = []
    for t in range(steps):
        base = {"episode": episode, "seed": episode, "family": "cut_in", "speed": 25.0, "step": t, "ay": 0.0, "ax": 0.0, "vy": 0.0,
                "scenario_params": "{}", "collision": collision if t == steps - 1 else ""}  # fmt: skip
        out.append({**base, "vehicle_id": 0, "role": "cav", "x": 25.0 * 0.05 * t, "y": 4.0, "vx": 25.0,
                    "action": 4 if t < steps - 1 else -1, "throttle": 0.0, "steering": 0.0, "brake": 0.0})  # fmt: skip
        if t not in hdv_missing:
            out.append({**base, "vehicle_id": 1, "role": "lead", "x": hdv_gap_m + 20.0 * 0.05 * t, "y": 4.0, "vx": 20.0,
                        "action": -1, "throttle": 0.0, "steering": 0.0, "brake": 0.0})  # fmt: skip
    return pd.DataFrame(out)


def test_discounted_from_next_sums_the_later_steps_only():
    np.testing.assert_allclose(discounted_from_next(np.array([5.0, 1.0, 2.0, 3.0]), 0.5), [1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3, 3, 0])


def test_a_crashed_episode_costs_the_crash_discounted_to_each_step_and_a_safe_one_none():
    scenario = ScenarioConfig()
    frame = pd.concat([rows(0, 6, collision="lead"), rows(1, 6)])
    t = buffer_targets(frame, COST, scenario, gamma=0.9, vehicles=2)
    assert len(t.episode) == 10  # every step but each episode's last
    np.testing.assert_allclose(t.crash[t.episode == 0], 0.9 ** np.arange(4, -1, -1))
    assert not t.crash[t.episode == 1].any()
    np.testing.assert_allclose(t.remaining(1e6)[t.episode == 0], t.step_cost[t.episode == 0] + 1e6 * t.crash[t.episode == 0])


def test_the_step_cost_is_the_objectives_discounted_terms_and_padding_rows_cost_nothing():
    scenario = ScenarioConfig()
    full = rows(0, 8, hdv_gap_m=12.0)
    states, present, controls = episode_scene(full)
    assert states.shape == (8, 2, 6) and present.all()
    scene = Scene(history=np.zeros((1, 1, 9)), edges_y=road_edges_y(scenario), scenario=scenario)
    cost = step_costs(COST, states, controls, np.full(8, 4), scene)
    assert np.all(cost > 0)  # closing on the lead: a TTC cost every step
    without_crash_term = ttc_objective(terms={})
    np.testing.assert_allclose(cost, step_costs(without_crash_term, states, controls, np.full(8, 4), scene))  # crash: not a step cost
    gaps = rows(0, 8, hdv_gap_m=12.0, hdv_missing=(2, 3))
    states_g, present_g, _ = episode_scene(gaps)
    assert not present_g[2:4].any() and (states_g[2:4, 1, 0] - states_g[2:4, 0, 0] == FAR_M).all()
    cost_g = step_costs(COST, states_g, controls, np.full(8, 4), scene)
    np.testing.assert_allclose(cost_g[[0, 1, 4, 5, 6, 7]], cost[[0, 1, 4, 5, 6, 7]])
    assert np.all(cost_g[2:4] < cost[2:4] * 1e-6 + 1e-9)  # the absent vehicle costs nothing


def test_no_episode_long_enough_is_refused():
    with pytest.raises(ValueError, match="at least two steps"):
        buffer_targets(rows(0, 1), COST, ScenarioConfig(), gamma=0.9, vehicles=2)
