"""The value's view of a scene state: CAV-relative, nearest HDVs first, absent slots zero."""

import numpy as np
import pytest

from pipeline.value.features import CAV_FEATURES, HDV_FEATURES, feature_names, value_features

EDGES = (-2.0, 10.0)


def state(x, y, vx=0.0, vy=0.0, ax=0.0, ay=0.0):
    return [x, y, vx, vy, ax, ay]


def test_the_layout_is_the_cav_then_the_nearest_hdvs_first_with_absent_slots_zero():
    states = np.array([state(0, 4, 25, 1, -2, 0.5), state(30, 4, 20), state(-8, 0, 26, -1)])
    f = value_features(states, np.array(0.25), EDGES, vehicles=3)
    names = feature_names(3)
    assert f.shape == (len(names),) == (len(CAV_FEATURES) + 3 * len(HDV_FEATURES),)
    get = dict(zip(names, f))
    assert (get["gap_low_edge_m"], get["gap_high_edge_m"], get["vx"], get["vy"], get["wheel"]) == (6.0, 6.0, 25.0, 1.0, 0.25)
    assert (get["hdv0_dx"], get["hdv0_dy"], get["hdv0_dvx"], get["hdv0_dvy"], get["hdv0_present"]) == (-8.0, -4.0, 1.0, -2.0, 1.0)
    assert (get["hdv1_dx"], get["hdv1_dvx"], get["hdv1_present"]) == (30.0, -5.0, 1.0)
    assert all(get[f"hdv2_{n}"] == 0.0 for n in HDV_FEATURES)


def test_more_hdvs_than_slots_keeps_the_nearest_and_padding_rows_never_count():
    states = np.array([state(0, 4), state(50, 4), state(10, 4), state(5, 8)])
    present = np.array([True, False, True])  # the one 10 m ahead is a padding row
    get = dict(zip(feature_names(2), value_features(states, np.array(0.0), EDGES, vehicles=2, present=present)))
    assert (get["hdv0_dx"], get["hdv0_dy"], get["hdv1_dx"]) == (5.0, 4.0, 50.0)
    get = dict(zip(feature_names(1), value_features(states, np.array(0.0), EDGES, vehicles=1)))
    assert (get["hdv0_dx"], get["hdv0_present"]) == (5.0, 1.0)


def test_batches_of_predicted_end_states_give_the_same_rows_as_one_by_one():
    rng = np.random.default_rng(0)
    states = rng.normal(size=(2, 5, 4, 6)) * 10  # (P, B, V, 6)
    wheel = rng.uniform(-1, 1, size=(1, 5))
    batch = value_features(states, wheel, EDGES, vehicles=4)
    assert batch.shape == (2, 5, len(feature_names(4)))
    np.testing.assert_array_equal(batch[1, 3], value_features(states[1, 3], wheel[0, 3], EDGES, vehicles=4))


def test_states_without_the_six_features_are_refused():
    with pytest.raises(ValueError, match="6 features"):
        value_features(np.zeros((3, 9)), np.array(0.0), EDGES, vehicles=2)
