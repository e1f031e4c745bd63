import numpy as np
import pandas as pd
import pytest

from pipeline.collect import run_episodes
from pipeline.data.recorder import EpisodeRecorder
from pipeline.sim.config import ScenarioConfig
from pipeline.sim.dynamics import G_MPS2
from pipeline.sim.motion import cav_acceleration_metrics, step_accelerations_mps2

DT = 0.05


def frame(episodes: list[list[tuple[float, float]]], collisions: list[bool]) -> pd.DataFrame:
    """A transitions frame with a CAV and one HDV row per step (the HDV's wild velocities
    must not count)."""
    rows = []
    for e, (velocities, crashed) in enumerate(zip(episodes, collisions)):
        for k, (vx, vy) in enumerate(velocities):
            last = k == len(velocities) - 1
            collision = "at_fault" if crashed and last else ""
            rows.append(dict(episode=e, step=k, role="cav", vx=vx, vy=vy, collision=collision))
            rows.append(dict(episode=e, step=k, role="at_fault", vx=100.0 * k, vy=0.0, collision=collision))
    return pd.DataFrame(rows).sample(frac=1.0, random_state=0)  # order must not matter


def test_accelerations_are_velocity_differences_within_episodes():
    f = frame([[(20.0, 0.0), (19.6, 0.0), (19.6, 0.3)], [(5.0, 0.0), (5.0, 0.0)]], [False, False])
    np.testing.assert_allclose(np.sort(step_accelerations_mps2(f)), np.sort([8.0, 6.0, 0.0]))  # no 20 -> 5 jump


def test_the_collision_step_is_left_out_and_the_limit_counted():
    f = frame([[(20.0, 0.0), (19.4, 0.0), (19.0, 0.0), (10.0, 0.0)]], [True])
    m = cav_acceleration_metrics(f, friction_coefficient=1.0)
    assert m["cav_peak_accel_mps2"] == pytest.approx(12.0)  # 0.6 m/s in 0.05 s; not the 180 of the impact
    assert m["cav_accel_over_limit_steps"] == 1
    assert cav_acceleration_metrics(f, friction_coefficient=1.3)["cav_accel_over_limit_steps"] == 0


def test_recorded_random_driving_stays_under_mu_g():
    from pipeline.collect import RandomPolicy

    recorder = EpisodeRecorder()
    run_episodes(ScenarioConfig(speed=25), RandomPolicy(np.random.default_rng(0)), [1, 2, 3], recorder=recorder,
                 progress=False)
    m = cav_acceleration_metrics(recorder.frame(), friction_coefficient=1.0)
    assert 3.0 < m["cav_peak_accel_mps2"] <= 1.01 * G_MPS2
