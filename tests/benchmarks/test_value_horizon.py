"""benchmarks.value_horizon: the value at the pair's predicted end state of each decision, the
state the planner's rollout of the recorded commands ends in."""

import numpy as np
import pytest
import torch

import pipeline.config
from benchmarks import value_horizon
from pipeline.data.buffer import read_buffer
from pipeline.planning.dynamics import LearnedDynamics, Scene
from pipeline.predictors.artifact import load_pair
from pipeline.sim.features import CONTROL_FEATURES
from pipeline.value.features import value_features
from pipeline.value.model import ValueModel, save_value
from pipeline.value.targets import episode_scene, episode_targets, road_edges_y
from tests.planning.helpers import ttc_objective

WINDOW, STEPS, VEHICLES, GAMMA = 5, 6, 6, 0.98
STEERING = CONTROL_FEATURES.index("steering")


@pytest.fixture
def value_dir(tmp_path):
    torch.manual_seed(0)
    return save_value(ValueModel(vehicles=VEHICLES, hidden=8, members=2, crash_cost=1e3, discount=GAMMA), tmp_path / "value")


def test_the_predicted_end_state_is_the_planners_rollout_of_the_recorded_actions(trained, tiny):
    scenario = pipeline.config.validate(tiny("plan_eval")).scenario
    f_cav, f_hdv = load_pair(trained / "outputs/models/linreg", window=WINDOW, kind="linreg")
    frame = read_buffer(trained / "data/warmup.parquet")
    episode = frame[frame["episode"] == frame["episode"].min()].sort_values(["step", "vehicle_id"])
    objective = ttc_objective()
    recorded, predicted, step_cost, crash, error = value_horizon.episode_end_states(
        episode, f_cav, f_hdv, objective, scenario, window=WINDOW, steps=STEPS, gamma=GAMMA, vehicles=VEHICLES
    )
    states, present, controls = episode_scene(episode)
    targets = episode_targets(episode, objective, scenario, gamma=GAMMA, vehicles=VEHICLES)
    assert len(predicted) == len(targets.episode) - STEPS - WINDOW + 1  # every decision with a window before and STEPS after
    edges = road_edges_y(scenario)
    actions = episode[episode["role"] == "cav"]["action"].to_numpy()
    checked = 0
    for j, t in enumerate(range(WINDOW - 1, len(targets.episode) - STEPS)):
        window = np.arange(t - WINDOW + 1, t + 1)
        if not present[window].all():
            continue  # an HDV the window does not see throughout is left out of the prediction; the planner's window would pad it
        history = np.zeros((WINDOW, states.shape[1], 9))
        history[..., :6] = states[window]
        history[:, 0, 6:] = controls[window - 1]  # an observation's commands led to its state: the buffer's row before
        dynamics = LearnedDynamics(f_cav, f_hdv, scenario, np.random.default_rng(0))
        dynamics.prepare(Scene(history=history, edges_y=edges, scenario=scenario))
        out = dynamics.rollout(actions[None, t : t + STEPS])
        np.testing.assert_allclose(out.controls[0], controls[t : t + STEPS], atol=1e-12)  # the actions' commands are the recorded ones
        expected = value_features(out.states[0, 0, -1], out.controls[0, -1, STEERING], edges, VEHICLES)
        np.testing.assert_allclose(predicted[j], expected, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(recorded[j], targets.features[t + STEPS])
        assert step_cost[j] == targets.step_cost[t + STEPS] and crash[j] == targets.crash[t + STEPS]
        assert error[j] == pytest.approx(np.hypot(*(out.states[0, 0, -1, 0, :2] - states[t + STEPS, 0, :2])))
        checked += 1
    assert checked >= 3


def test_the_benchmark_publishes_each_values_honesty_at_both_end_states(trained, value_dir, tmp_path, capsys):
    value_horizon.main(["--pair", str(trained / "outputs/models/linreg"), "--values", f"v={value_dir}", "--buffers", str(trained / "data"),
                        "--page", "horizon", "--results-dir", str(tmp_path / "results"), "predictor=linreg", "h=3"])  # fmt: skip
    page = (tmp_path / "results/horizon.md").read_text()
    row = next(line for line in page.splitlines() if line.startswith("| v |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1].endswith("(3)")  # the tiny warm-up's 3 episodes of ≥ 5 + 13 steps
    for rho in cells[2:5]:
        assert -1 <= float(rho) <= 1
    assert "h=3 planned + 10 tail" in page  # the horizon is the config's: h plus the cost's tail


@pytest.mark.parametrize("broken", ["value", "buffers"])
def test_a_missing_value_or_buffer_folder_is_refused_naming_it_before_any_page(trained, value_dir, tmp_path, capsys, broken):
    missing = tmp_path / "nowhere"
    args = {"value": str(value_dir), "buffers": str(trained / "data")}
    args[broken] = str(missing)
    with pytest.raises(SystemExit) as e:
        value_horizon.main(["--pair", str(trained / "outputs/models/linreg"), "--values", f"v={args['value']}", "--buffers", args["buffers"],
                            "--page", "horizon", "--results-dir", str(tmp_path / "results"), "predictor=linreg"])  # fmt: skip
    assert e.value.code == 1
    assert str(missing) in capsys.readouterr().err
    assert not (tmp_path / "results").exists()
