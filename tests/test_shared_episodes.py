"""An episode depends on its seed only: a run split across processes (`jobs`) gives the same
episodes, transitions and metrics as one process, and an episode run alone gives what it gives
inside the run."""

from __future__ import annotations

import os

import pandas as pd
import pytest

from pipeline.config import validate
from pipeline.evaluation import SHARES_PER_PROCESS, evaluate, shares_of
from pipeline.predictors.artifact import save_pair
from tests.planning.test_golden_decisions import handmade_pair

TIMING = ("decision_ms_p50", "decision_ms_p99")  # wall time: the one thing that may differ


def _same(a: dict, b: dict) -> None:
    assert {k: v for k, v in a.items() if k not in TIMING} == {k: v for k, v in b.items() if k not in TIMING}


@pytest.fixture
def pair(tmp_path):
    return str(save_pair(handmade_pair(), tmp_path / "pair"))


def test_shares_cover_every_episode_once():
    for total in (1, 2, 5, 17, 172):
        for jobs in (1, 2, 3, 8):
            shares = shares_of(total, jobs)
            assert [first for first, _ in shares] == [0] + list(pd.Series([c for _, c in shares]).cumsum()[:-1])
            assert sum(count for _, count in shares) == total and all(count > 0 for _, count in shares)
            assert len(shares) == (1 if jobs == 1 else min(total, SHARES_PER_PROCESS * jobs))


def test_a_run_shared_by_two_processes_gives_the_same_episodes(tiny, pair):
    app = validate(tiny("plan_eval", "speed=20", "episodes=3", "planner=cem", "h=3", "predictor=linreg"))
    one, one_frame, _ = evaluate(app, models_dir=pair, progress=False, jobs=1)
    two, two_frame, _ = evaluate(app, models_dir=pair, progress=False, jobs=2)
    _same(one, two)
    pd.testing.assert_frame_equal(one_frame, two_frame)
    assert one_frame["episode"].nunique() == 3


def test_an_episode_alone_decides_as_it_does_inside_the_run(tiny, pair):
    """The planner draws from the episode's own stream: the third episode run by itself
    (first_episode=2) takes the same actions as the third of three."""
    app = validate(tiny("plan_eval", "speed=20", "episodes=3", "planner=cem", "h=3", "predictor=linreg"))
    _, whole, _ = evaluate(app, models_dir=pair, progress=False)
    alone_app = validate(tiny("plan_eval", "speed=20", "episodes=1", "planner=cem", "h=3", "predictor=linreg"))
    _, alone, _ = evaluate(alone_app, models_dir=pair, progress=False, first_episode=2)
    third = whole[whole["episode"] == 2].assign(episode=0).reset_index(drop=True)
    pd.testing.assert_frame_equal(third, alone)


def test_a_grid_shared_by_two_processes_gives_the_same_cells(tiny):
    # the grid's two slowest speeds: 8 cells, each process a share of several
    app = validate(tiny("plan_eval", "scenario=ncap_ccrb", "scenario.ncap_ccrb.speed_kph.values=[50,54]", "planner=brake"))
    rows_one, rows_two = [], []
    one, _, _ = evaluate(app, progress=False, episode_rows=rows_one, jobs=1)
    two, _, _ = evaluate(app, progress=False, episode_rows=rows_two, jobs=2)
    _same(one, two)
    assert rows_one == rows_two and len(rows_one) == one["grid_cells"] == 8
    assert len({row["cell"] for row in rows_two}) == 8


def test_a_cell_alone_is_the_episode_it_is_inside_its_grid(tiny, pair):
    """A grid cell's seeds come from its id: the CEM planner (which draws) takes the same actions in a
    cell run alone as in that cell of the whole grid, and the seed does not depend on the cell's place."""
    family = "ncap_ccrb"
    planner = ["planner=cem", "h=3", "n=10", "predictor=linreg"]
    rows = []
    _, whole, _ = evaluate(validate(tiny("plan_eval", f"scenario={family}", *planner)), models_dir=pair, progress=False, episode_rows=rows)
    cell = rows[7]["cell"]
    alone_rows = []
    _, alone, _ = evaluate(validate(tiny("plan_eval", f"scenario={family}", f"scenario.{family}.cell={cell}", *planner)),
                           models_dir=pair, progress=False, episode_rows=alone_rows)  # fmt: skip
    assert alone_rows[0]["seed"] == rows[7]["seed"]
    inside = whole[whole["episode"] == 7].assign(episode=0).reset_index(drop=True)
    pd.testing.assert_frame_equal(inside, alone)


def test_jobs_zero_takes_every_core_except_in_a_parallel_sweeps_job(monkeypatch):
    import os
    from types import SimpleNamespace

    from hydra.core.hydra_config import HydraConfig

    from pipeline import stage

    assert stage.episode_processes(3) == 3
    monkeypatch.setattr(stage, "_sweep_dir", lambda: None)
    assert stage.episode_processes(0) == (os.cpu_count() or 1)  # a single run
    monkeypatch.setattr(stage, "_sweep_dir", lambda: "/sweep")
    for target, expected in (("hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher", 1),
                             ("hydra._internal.core_plugins.basic_launcher.BasicLauncher", os.cpu_count() or 1)):  # fmt: skip
        monkeypatch.setattr(HydraConfig, "get", staticmethod(lambda t=target: SimpleNamespace(launcher={"_target_": t})))
        assert stage.episode_processes(0) == expected
    assert stage.episode_processes(2) == 2  # as given, in any sweep


def test_the_core_meter_is_the_busy_share_of_cpu_time_between_entry_and_exit(monkeypatch):
    """busy / total jiffies between entry and exit, times the cores; None where /proc/stat
    cannot be read; and on this machine a busy loop in the block keeps at least part of a core busy."""
    import time

    from pipeline import stage

    reads = iter([(100, 1000), (100 + 150, 1000 + 200)])  # 150 of 200 jiffies busy
    monkeypatch.setattr(stage, "_cpu_times", lambda: next(reads))
    monkeypatch.setattr(stage.os, "cpu_count", lambda: 2)
    with stage.CoreMeter() as meter:
        pass
    assert meter.busy_cores == 2 * 150 / 200
    monkeypatch.setattr(stage, "_cpu_times", lambda: None)
    with stage.CoreMeter() as unknown:
        pass
    assert unknown.busy_cores is None
    monkeypatch.undo()
    with stage.CoreMeter() as real:
        end = time.perf_counter() + 0.5
        while time.perf_counter() < end:
            pass
    assert 0.5 <= real.busy_cores <= os.cpu_count()
