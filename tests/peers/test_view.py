"""The fixed-size view: one length whatever the number of vehicles, nearest first, padded with a
presence column, relative to the CAV and scaled; the training env and the planner see the same."""

import numpy as np
import pytest

from pipeline.errors import ConfigError
from pipeline.peers import view as v
from pipeline.peers.view import CAV_FEATURES, HDV_FEATURES, FixedView

EDGES = (-2.0, 10.0)


def obs_with(hdvs: list[tuple[float, float, float, float]]) -> np.ndarray:
    """The CAV at (100, 4) driving at 25 m/s with gas 0.6, then HDVs (x, y, vx, vy)."""
    rows = [[100.0, 4.0, 25.0, 0.5, 1.0, -2.0, 0.6, -0.2, 0.0]]
    rows += [[x, y, vx, vy, 0.5, 0.0, 0.0, 0.0, 0.0] for x, y, vx, vy in hdvs]
    return np.array(rows)


@pytest.mark.parametrize("k", [0, 1, 3, 6, 11])
def test_the_view_has_one_length_whatever_the_number_of_vehicles(k):
    view = FixedView(6)
    out = view(obs_with([(100.0 + 10 * i, 0.0, 24.0, 0.0) for i in range(k)]), EDGES)
    assert out.shape == (len(CAV_FEATURES) + 6 * len(HDV_FEATURES),) == (view.size,)
    assert out.dtype == np.float32
    rows = out[len(CAV_FEATURES):].reshape(6, len(HDV_FEATURES))
    assert rows[:, 0].tolist() == [1.0] * min(k, 6) + [0.0] * (6 - min(k, 6))  # presence
    assert not rows[min(k, 6):].any()  # padding rows are all zero


def test_rows_are_relative_to_the_cav_scaled_and_keep_the_env_order():
    out = FixedView(2)(obs_with([(110.0, 8.0, 20.0, -1.0), (75.0, 4.0, 30.0, 0.0), (300.0, 0.0, 25.0, 0.0)]), EDGES)
    own, rows = out[: len(CAV_FEATURES)], out[len(CAV_FEATURES):].reshape(2, len(HDV_FEATURES))
    assert own.tolist() == pytest.approx([6.0 / v.LATERAL_SCALE_M, 6.0 / v.LATERAL_SCALE_M, 1.0, 0.5 / 25, 0.1, -0.2, 0.6, -0.2, 0.0])
    assert rows[0].tolist() == pytest.approx([1, 10 / v.POSITION_SCALE_M, 4 / v.LATERAL_SCALE_M, -5 / 10, -1.5 / 10, 0.05, 0])
    assert rows[1, 1] == pytest.approx(-25 / v.POSITION_SCALE_M)  # the third (farthest) row is left out


def test_far_values_are_clipped():
    out = FixedView(1)(obs_with([(100.0 + 5000.0, 0.0, 25.0, 0.0)]), EDGES)
    assert out.max() == v.CLIP


@pytest.mark.parametrize("vehicles", [0, 65, 2.5, True])
def test_a_bad_vehicle_count_is_refused_naming_the_key(vehicles):
    with pytest.raises(ConfigError, match="peer.vehicles"):
        FixedView(vehicles)


def test_a_malformed_observation_is_refused():
    with pytest.raises(ValueError, match="rows"):
        FixedView(2)(np.zeros((3, 6)), EDGES)


def test_the_training_env_sees_what_the_planner_computes_from_the_raw_observation():
    from pipeline.peers.envs import ViewObservation
    from pipeline.sim.config import ScenarioConfig
    from pipeline.sim.env import CrashImminentEnv

    scenario = ScenarioConfig.from_dict({"family": "mixed", "speed": 25, "traffic_vehicles": 4})
    raw, wrapped = CrashImminentEnv(scenario.to_dict()), ViewObservation(CrashImminentEnv(scenario.to_dict()), FixedView(3))
    obs, _ = raw.reset(seed=7)
    seen, _ = wrapped.reset(seed=7)
    for action in [4, 0, 2, 7, 4]:
        assert np.array_equal(seen, FixedView(3)(obs, raw.road_edges_y))
        obs, *_ = raw.step(action)
        seen, *_ = wrapped.step(action)
