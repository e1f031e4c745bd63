"""The regulatory grid families: cell ids, the catalogue's geometry as each cell sets it up, the
regulation's "must avoid" rules, the grid as config, and plan_eval running a whole grid."""

import math

import numpy as np
import pytest

from pipeline.config import recorded_config, validate
from pipeline.errors import ConfigError
from pipeline.sim.config import ScenarioConfig
from pipeline.sim.env import DT_S, CrashImminentEnv
from pipeline.sim.families import FAMILIES, grid_families
from pipeline.sim.families.grid import FOLLOWER_MARGIN_M, Axis
from pipeline.sim.families.r157 import LEAD_IN_S, R157CutInParams, intrusion_time_s, min_time_gap_s

KEEP, BRAKE = 4, 1
KPH = 3.6


def env_at(family: str, cell: str, **shared) -> CrashImminentEnv:
    env = CrashImminentEnv(config={"family": family, family: {"cell": cell}, **shared})
    env.reset(seed=0)
    return env


def steps_until(env, seconds: float, action: int = KEEP) -> None:
    for _ in range(int(round(seconds / DT_S))):
        env.step(action)


def free_gap_m(env, front: int = 1, rear: int = 0) -> float:
    m = env.state_matrix()
    return m[front, 0] - m[rear, 0] - 5.0


def test_cell_ids_are_built_from_the_values_and_survive_refining_the_grid():
    coarse = R157CutInParams()
    assert coarse.cells()[0].id == "v20kph_dv-10kph_gap0m_vy0.5mps_left"
    assert "v130kph_dv-30kph_gap40m_vy1.75mps_left" in coarse.cell_ids()
    fine = R157CutInParams(gap_m={"range": [0.0, 60.0, 10.0]}, sides=["left", "right"])
    assert set(coarse.cell_ids()) < set(fine.cell_ids())
    assert len(fine.cells()) > 2 * len(coarse.cells())
    for cell in coarse.cells():  # the same values under the same id
        assert fine.cell_of(cell.id).values == cell.values


def test_a_cell_is_addressed_by_id_and_a_wrong_id_names_the_key_and_the_nearest():
    params = R157CutInParams(cell="v60kph_dv-30kph_gap20m_vy1.75mps_left")
    assert params.selected().values["gap_m"] == 20.0 and params.cell_ids() == ("v60kph_dv-30kph_gap20m_vy1.75mps_left",)
    with pytest.raises(ConfigError, match=r"^scenario\.r157_cut_in\.cell: no cell 'v61kph.*did you mean 'v60kph"):
        R157CutInParams(cell="v61kph_dv-30kph_gap20m_vy1.75mps_left")
    with pytest.raises(ConfigError, match=r"^scenario\.r157_cut_in\.cell: a grid family's episode is one of its cells"):
        CrashImminentEnv(config={"family": "r157_cut_in"})


@pytest.mark.parametrize(
    "value, message",
    [
        ({"range": [0.0, 60.0, -10.0]}, r"gap_m\.range must have low <= high and a positive step"),
        ({"range": [0.0, 60.0]}, r"gap_m\.range must be \[low, high, step\]"),
        ({"values": ["x"]}, r"gap_m\.values must be a list of finite numbers"),
        ({"steps": 3}, r"gap_m: unknown axis key\(s\) \['steps'\]"),
        ({"values": [-5.0]}, r"gap_m values must be non-negative"),
        ({}, r"gap_m is an empty axis"),
    ],
)
def test_a_malformed_axis_is_refused_naming_its_key(value, message):
    with pytest.raises(ConfigError, match=r"^scenario\.r157_cut_in\." + message):
        R157CutInParams(gap_m=value)


def test_the_grid_is_config_on_the_command_line(tiny):
    app = validate(tiny("plan_eval", "scenario=r157_cut_in", "scenario.r157_cut_in.gap_m.range=[0,60,30]"))
    params = app.scenario.family_params("r157_cut_in")
    assert params.points("gap_m") == (0.0, 30.0, 60.0) and isinstance(params.gap_m, Axis)
    with pytest.raises(ConfigError, match=r"^scenario\.r157_cut_in\.cell: no cell"):
        validate(tiny("plan_eval", "scenario=r157_cut_in", "scenario.r157_cut_in.cell=nowhere"))


def test_r157_cut_in_starts_its_lane_change_at_the_gap_with_the_catalogues_lateral_speed():
    cell = "v90kph_dv-30kph_gap20m_vy1.75mps_left"
    env = env_at("r157_cut_in", cell)
    m = env.state_matrix()
    assert m[1, 2] - m[0, 2] == pytest.approx(-30 / KPH) and m[0, 2] == pytest.approx(90 / KPH)
    steps_until(env, LEAD_IN_S)
    assert free_gap_m(env) == pytest.approx(20.0, abs=1e-6)
    lateral = []
    for _ in range(80):
        env.step(KEEP)
        lateral.append(abs(env.state_matrix()[1, 3]))
    assert max(lateral) == pytest.approx(1.75, rel=0.08)  # the tyres track the sinusoid's peak within 8%


def test_r157_cut_in_must_avoid_rule_by_hand():
    """v 90 km/h, v_rel -30 km/h (8.33 m/s), gap 20 m, vy 1.75 m/s on 4 m lanes: the lane change
    lasts pi 4 / (2 1.75) = 3.590 s; 0.3 m of intrusion is at acos(1 - 2 1.3 / 4) / pi of it =
    1.386 s, the gap then 20 - 8.33 x 1.386 = 8.45 m, TTC 1.014 s > 8.33 / 12 + 0.35 = 1.044 s? No:
    a collision here may be unavoidable. At gap 40 m: TTC 3.414 s > 1.044 s: must avoid."""
    params, scenario = R157CutInParams(), ScenarioConfig()
    lane_change_s = math.pi * 4.0 / (2 * 1.75)
    assert intrusion_time_s(lane_change_s, 4.0) == pytest.approx(lane_change_s * math.acos(1 - 2 * 1.3 / 4) / math.pi)
    near = params.cell_of("v90kph_dv-30kph_gap20m_vy1.75mps_left").values
    far = params.cell_of("v90kph_dv-30kph_gap40m_vy1.75mps_left").values
    closing = 30 / KPH
    ttc_near = (20 - closing * intrusion_time_s(lane_change_s, 4.0)) / closing
    assert ttc_near == pytest.approx(1.0140, abs=1e-3) and ttc_near < closing / 12 + 0.35
    assert params.must_avoid(near, scenario) is False and params.must_avoid(far, scenario) is True


def test_the_must_avoid_rule_does_not_apply_where_the_cutting_in_car_cannot_hold_its_lane_change():
    """A 3 m/s lateral speed at 33 m/s (130 km/h less 10) on a wet road overshoots the lane and
    spins the cutting-in car before it reaches the CAV; on the dry road it holds. At 30 km/h the
    same lateral speed needs a 0.35 rad heading, and holds on both roads."""
    params = R157CutInParams()
    fast = params.cell_of("v130kph_dv-10kph_gap40m_vy3mps_left").values
    slow = params.cell_of("v40kph_dv-10kph_gap40m_vy3mps_left").values
    dry, wet = ScenarioConfig(), ScenarioConfig(friction_coefficient=0.6)
    assert params.must_avoid(fast, dry) is True and params.must_avoid(fast, wet) is None
    assert params.must_avoid(slow, dry) is True and params.must_avoid(slow, wet) is True
    env = env_at("r157_cut_in", "v130kph_dv-10kph_gap40m_vy3mps_left", friction_coefficient=0.6)
    car = next(v for v in env.road.vehicles if v.role == "at_fault")
    headings = [abs(car.heading) for _ in range(120) if env.step(KEEP)[2] is False]
    assert max(headings) > 0.5 and not env.vehicle.crashed  # it spun, the CAV untouched


def test_r157_minimum_time_gap_matches_the_catalogues_lead_braking_pairs():
    for speed_kph, gap_s in ((7.2, 1.0), (10, 1.1), (20, 1.2), (30, 1.3), (40, 1.4), (50, 1.5), (60, 1.6)):
        assert min_time_gap_s(speed_kph) == pytest.approx(gap_s, abs=1e-9)
    assert min_time_gap_s(130) == pytest.approx(2.3)


def test_r157_lead_brake_headway_and_delivered_deceleration():
    env = env_at("r157_lead_brake", "v72kph_thw1.4s_a6mps2")
    assert free_gap_m(env) == pytest.approx(1.4 * 20.0, abs=1e-9)
    steps_until(env, LEAD_IN_S + 0.6)  # the brake builds up in 0.3 s
    decel = [-env.state_matrix()[1, 4] for _ in range(10) if env.step(BRAKE)]
    assert np.mean(decel) == pytest.approx(6.0, rel=0.01)
    wet = env_at("r157_lead_brake", "v72kph_thw1.4s_a6mps2", friction_coefficient=0.6)
    steps_until(wet, LEAD_IN_S + 0.6)
    decel = [-wet.state_matrix()[1, 4] for _ in range(10) if wet.step(BRAKE)]
    assert max(decel) <= 0.6 * 9.81 * 1.01  # what the tyres give on a wet road


def test_r157_cut_out_reveals_the_stationary_car_at_the_cells_distance():
    env = env_at("r157_cut_out", "v72kph_obst70m_vy1.75mps_left")
    m = env.state_matrix()
    assert m[1, 0] == pytest.approx(2.0 * 20.0) and m[2, 2] == 0.0 and m[2, 1] == m[0, 1]  # lead 2 s ahead; the obstacle parked in the lane
    steps_until(env, LEAD_IN_S)
    assert free_gap_m(env, front=2, rear=1) == pytest.approx(70.0, abs=1e-6)
    steps_until(env, 4.0)
    assert env.state_matrix()[1, 1] == pytest.approx(0.0, abs=0.3) and env.state_matrix()[2, 2] == 0.0  # the lead has left the lane


def test_ncap_ccrb_headway_is_bumper_to_bumper():
    env = env_at("ncap_ccrb", "v50kph_gap12m_a6mps2")
    assert free_gap_m(env) == pytest.approx(12.0) and env.state_matrix()[0, 2] == pytest.approx(50 / KPH)


@pytest.mark.parametrize("family", grid_families())
def test_no_following_traffic_reaches_the_cav_even_when_it_stops_at_once(family):
    """The env's follower starts further behind than it drives in the cell: braking to a
    standstill from the fastest, longest cell, it never comes within the margin."""
    params = FAMILIES[family].params()
    cell = max(params.cells(), key=lambda c: params.scene(c.values, ScenarioConfig()).duration_s * params.scene(c.values, ScenarioConfig()).speeds_mps["cav"])
    env = env_at(family, cell.id)
    closest = math.inf
    while True:
        _, _, terminated, truncated, info = env.step(BRAKE)
        m = env.state_matrix()
        closest = min(closest, m[0, 0] - m[3, 0])
        if terminated or truncated:
            break
    assert info["collision"] != "follower" and closest > FOLLOWER_MARGIN_M


@pytest.mark.parametrize("family", grid_families())
def test_the_grids_hdvs_stay_inside_the_friction_circle(family):
    params = FAMILIES[family].params()
    limit = 9.81 * DT_S * 1.01
    for cell in params.cells()[:: max(1, len(params.cells()) // 5)]:
        env = env_at(family, cell.id)
        last = env.state_matrix()[:3, 2:4]
        for _ in range(env.max_steps):
            _, _, terminated, truncated, _ = env.step(KEEP)
            velocity = env.state_matrix()[:3, 2:4]
            if terminated:
                break
            assert np.hypot(*(velocity - last).T).max() <= limit, cell.id
            last = velocity
            if truncated:
                break


def test_recorded_configs_carry_only_the_grid_that_ran(tiny):
    stochastic = recorded_config(validate(tiny("plan_eval", "scenario=mixed")), "plan_eval")
    assert not set(grid_families()) & set(stochastic["scenario"])
    grid = recorded_config(validate(tiny("plan_eval", "scenario=ncap_ccrb")), "plan_eval")
    assert set(grid_families()) & set(grid["scenario"]) == {"ncap_ccrb"}


@pytest.mark.slow  # a whole grid through plan_eval (about 20 s)
def test_plan_eval_runs_every_cell_of_a_grid_without_a_cell_and_one_with(tiny):
    from pipeline.evaluation import evaluate

    rows: list[dict] = []
    metrics, _, _ = evaluate(validate(tiny("plan_eval", "scenario=ncap_ccrb", "planner=brake", "episodes=3")), episode_rows=rows)
    cells = FAMILIES["ncap_ccrb"].params().cell_ids()
    assert metrics["episodes"] == metrics["grid_cells"] == len(cells) == 20
    assert [r["cell"] for r in rows] == list(cells) and {r["family"] for r in rows} == {"ncap_ccrb"}
    one: list[dict] = []
    evaluate(validate(tiny("plan_eval", "scenario=ncap_ccrb", "planner=brake", "scenario.ncap_ccrb.cell=v90kph_gap40m_a6mps2")), episode_rows=one)
    assert [r["cell"] for r in one] == ["v90kph_gap40m_a6mps2"]
    assert {k: v for k, v in one[0].items()} == {k: v for k, v in rows[cells.index("v90kph_gap40m_a6mps2")].items() if k != "seed"} | {"seed": 0}
