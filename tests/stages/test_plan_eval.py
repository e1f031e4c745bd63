import json
import os
import shutil

import numpy as np
import pytest

from pipeline.collect import episode_seeds
from pipeline.data.buffer import buffer_config, read_buffer
from pipeline.predictors import ArtifactError
from pipeline.stage import TIMING_CONTEXT, episode_processes
from stages import plan_eval, train_predictors, warmup_collect

EVAL_KEYS = {
    "success_rate",
    "episodes",
    "crashes_at_fault",
    "crashes_lead",
    "crashes_follower",
    "crashes_traffic",
    "crashes_road_edge",
    "min_ttc_s",
    "decision_ms_p50",
    "decision_ms_p99",
    "cav_peak_accel_mps2",
    "cav_accel_over_limit_steps",
    "cav_peak_side_slip_rad",
    "cav_spin_episodes",
}
CRASH_KEYS = ("crashes_at_fault", "crashes_lead", "crashes_follower", "crashes_traffic", "crashes_road_edge")


@pytest.fixture(scope="module")
def models_dir(tmp_path_factory, trained_once):
    """A linreg pair for the tests that only need some artifact: this module's copy of the
    session's tiny pair (tests/conftest.py: trained_once)."""
    root = tmp_path_factory.mktemp("shared")
    shutil.copytree(trained_once / "outputs" / "models", root / "models", symlinks=True)
    return root / "models"


def cav_transitions(df):
    return int(((df["role"] == "cav") & (df["action"] >= 0)).sum())


def test_plan_eval_end_to_end(tiny, tmp_path):
    warmup_collect.run(tiny("warmup_collect", "episodes=4", run="warm"))
    train_predictors.run(tiny("train_predictors", "predictor.epochs=2", run="train"))
    m = plan_eval.run(tiny("plan_eval", "episodes=2", "n=5", "h=2", run="eval"))

    on_disk = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    timing = json.loads((tmp_path / "eval" / "timing.json").read_text())  # decision times: not hashed by DVC
    context = {"episode_processes": episode_processes(0), "cpus": os.cpu_count()}
    assert context.items() <= timing.items() and 0 < timing["busy_cores"] <= os.cpu_count()  # what the times depend on
    assert not set(TIMING_CONTEXT) & set(on_disk)
    on_disk |= timing
    assert EVAL_KEYS <= set(m) and EVAL_KEYS <= set(on_disk)
    assert on_disk["success_rate"] == m["success_rate"]
    assert m["episodes"] == 2
    assert 0.0 <= m["success_rate"] <= 1.0
    assert m["successes"] + sum(m[k] for k in CRASH_KEYS) == 2  # every episode ends one way
    assert m["success_rate"] == pytest.approx(m["successes"] / 2)
    assert 0 < m["decision_ms_p50"] <= m["decision_ms_p99"]
    assert m["min_ttc_s"] is None or m["min_ttc_s"] >= 0

    experience = tmp_path / "data" / "experience" / "escape-linreg-mixed-v20.0-n5-h2-seed0.parquet"
    assert m["experience"] == str(experience) and experience.is_file()
    df = read_buffer(experience)
    assert df["episode"].nunique() == 2
    assert sorted(df["seed"].unique()) == list(episode_seeds(0, 2))
    assert m["decisions"] == cav_transitions(df)  # one decision per executed transition
    assert set(df.loc[df["role"] == "cav", "action"]) <= set(range(-1, 9))
    last = df.sort_values("step").groupby("episode").tail(1)
    assert (last["collision"] != "").sum() == sum(m[k] for k in CRASH_KEYS)
    assert buffer_config(experience)["stage"] == "plan_eval"

    # the same run again: a new experience file, the first one untouched and the same episodes
    before = experience.stat().st_mtime_ns
    m2 = plan_eval.run(tiny("plan_eval", "episodes=2", "n=5", "h=2", run="eval"))
    second = experience.with_name("escape-linreg-mixed-v20.0-n5-h2-seed0-2.parquet")
    assert m2["experience"] == str(second) and second.is_file()
    assert experience.stat().st_mtime_ns == before
    df2 = read_buffer(second)
    cols = ["episode", "step", "role", "x", "y", "action", "collision"]
    assert df2[cols].equals(df[cols])  # seeded: the same episodes
    assert m2["success_rate"] == m["success_rate"]
    third = plan_eval.run(tiny("plan_eval", "episodes=2", "n=5", "h=2", run="eval"))["experience"]
    assert third.endswith("seed0-3.parquet")
    assert len(list((tmp_path / "data" / "experience").glob("*.parquet"))) == 3


def test_noop_never_avoids_the_crash(tiny, tmp_path):
    # no model artifact exists here: the baselines must not need one
    m = plan_eval.run(tiny("plan_eval", "planner=noop", "episodes=5"))
    assert m["episodes"] == 5
    assert m["success_rate"] == 0.0 and m["successes"] == 0
    assert sum(m[k] for k in CRASH_KEYS) == 5
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["success_rate"] == 0.0
    df = read_buffer(m["experience"])
    assert set(df.loc[(df["role"] == "cav") & (df["action"] >= 0), "action"]) == {4}
    assert "noop-linreg-mixed" in os.path.basename(m["experience"])


def test_oracle_runs_without_model_artifacts(tiny):
    m = plan_eval.run(tiny("plan_eval", "planner=oracle", "episodes=1", "n=3", "h=2"))
    assert m["episodes"] == 1 and EVAL_KEYS <= set(m)


def test_missing_model_artifact_names_the_path_and_the_stage(tiny, tmp_path):
    expected = tmp_path / "outputs" / "models" / "linreg"  # the pair's folder: the unit that is published
    with pytest.raises(ArtifactError, match=r"no such model folder.*train_predictors") as info:
        plan_eval.run(tiny("plan_eval", "episodes=1", "n=5", "h=2"))
    assert str(expected) in str(info.value)
    assert not (tmp_path / "run" / "metrics.json").exists()
    assert not (tmp_path / "data" / "experience").exists()  # no experience from a failed run


@pytest.mark.parametrize("jobs, loads", [(1, "run_share"), (2, "_parallel")], ids=["one-process", "worker-processes"])
def test_a_pair_replaced_while_the_run_starts_is_refused_not_mixed_in(tiny, trained, monkeypatch, jobs, loads):
    """The run records the pair it checked; a training run that publishes another pair into the
    same folder before the episodes load it makes the run fail naming the folder, instead of
    driving (some of) its episodes with a pair its params do not name. With jobs=2 the worker
    processes load the pair and refuse it."""
    from pipeline import evaluation

    real = getattr(evaluation, loads)

    def retrained_first(*args, **kwargs):
        train_predictors.run(tiny("train_predictors", "predictor.epochs=2", "seed=5", run="again"))
        return real(*args, **kwargs)

    monkeypatch.setattr(evaluation, loads, retrained_first)
    with pytest.raises(ArtifactError, match=r"replaced while it ran") as info:
        plan_eval.run(tiny("plan_eval", "episodes=2", "n=5", "h=2", f"jobs={jobs}"))
    assert str(trained / "outputs" / "models" / "linreg") in str(info.value)
    assert not (trained / "run" / "metrics.json").exists()
    assert not list((trained / "data").glob("experience/*"))  # no buffer from the refused run


def test_record_writes_a_gif_of_the_first_episode(tiny, tmp_path, models_dir):
    from PIL import Image

    plan_eval.run(tiny("plan_eval", f"paths.models_dir={models_dir}", "episodes=1", "n=5", "h=2", "record=true"))
    gif = tmp_path / "run" / "episode.gif"
    assert gif.is_file()
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.size == (800, 200)  # scenario.screen_width x screen_height
        assert getattr(im, "n_frames", 1) > 10
    # without record, no GIF
    plan_eval.run(tiny("plan_eval", f"paths.models_dir={models_dir}", "episodes=1", "n=5", "h=2", run="norec"))
    assert not (tmp_path / "norec" / "episode.gif").exists()


def test_tracking_logs_the_success_rate(tiny, tmp_path, models_dir):
    m = plan_eval.run(
        tiny("plan_eval", f"paths.models_dir={models_dir}", "episodes=2", "n=5", "h=2", "planner=cem", tracking=True)
    )
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    runs = mlflow.search_runs(experiment_names=["crash-avoidance"])
    assert len(runs) == 1
    run = runs.iloc[0]
    assert run["tags.stage"] == "plan_eval"
    assert run["params.planner"] == "cem"
    assert run["params.n"] == "5" and run["params.h"] == "2"
    assert run["metrics.success_rate"] == pytest.approx(m["success_rate"])
    assert run["metrics.episodes"] == 2
    assert run["metrics.decision_ms_p99"] == pytest.approx(m["decision_ms_p99"])
    artifacts = {a.path for a in mlflow.tracking.MlflowClient().list_artifacts(run["run_id"])}
    assert {"metrics.json", "config.resolved.yaml"} <= artifacts
    assert np.isfinite(run["metrics.decision_ms_p50"])


def test_models_from_a_tracking_run_give_the_same_success_as_local_files(tiny, warmed):
    tmp_path = warmed
    m = train_predictors.run(tiny("train_predictors", "predictor.epochs=2", run="t", tracking=True))
    assert m["mlflow_run_id"]
    local = plan_eval.run(tiny("plan_eval", "episodes=3", "n=5", run="local"))
    shutil.rmtree(tmp_path / "outputs" / "models")  # the trainer's disk is gone: only the tracking store remains
    remote = plan_eval.run(
        tiny("plan_eval", "episodes=3", "n=5", f"predictor.source={m['mlflow_run_id']}", run="remote", tracking=True)
    )
    assert (remote["success_rate"], remote["successes"]) == (local["success_rate"], local["successes"])
    with pytest.raises(ArtifactError, match="predictor.source"):
        plan_eval.run(tiny("plan_eval", "episodes=1", "predictor.source=not-a-run", run="bad"))


def test_the_pair_is_a_registered_mlflow_model_loadable_by_version_and_alias(tiny, warmed):
    import mlflow
    import mlflow.pyfunc

    from pipeline.predictors.mlflow_model import example_input

    tmp_path = warmed
    train_predictors.run(tiny("train_predictors", "predictor.epochs=2", run="t", tracking=True))
    train_predictors.run(tiny("train_predictors", "predictor.epochs=1", run="t2", tracking=True))
    mlflow.set_tracking_uri(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    client = mlflow.tracking.MlflowClient()
    versions = sorted(int(v.version) for v in client.search_model_versions("name='crash-avoidance-linreg'"))
    assert versions == [1, 2]
    client.set_registered_model_alias("crash-avoidance-linreg", "champion", "1")

    model = mlflow.pyfunc.load_model("models:/crash-avoidance-linreg/1")
    assert model.metadata.signature is not None
    out = model.predict(example_input(5))
    assert list(out.columns) == ["x", "y", "vx", "vy", "ax", "ay"] and np.isfinite(out.to_numpy()).all()
    mlflow.set_tracking_uri("")

    by_version = plan_eval.run(tiny("plan_eval", "episodes=2", "n=5", "predictor.source=models:/crash-avoidance-linreg/1", run="v1", tracking=True))
    by_alias = plan_eval.run(tiny("plan_eval", "episodes=2", "n=5", "predictor.source=models:/crash-avoidance-linreg@champion", run="al", tracking=True))
    assert by_version["successes"] == by_alias["successes"]
    with pytest.raises(ArtifactError, match="no such registered model version"):
        plan_eval.run(tiny("plan_eval", "episodes=1", "predictor.source=models:/crash-avoidance-linreg/9", run="bad", tracking=True))


def test_side_slip_tracker_counts_the_episodes_that_spin():
    """`cav_spin_episodes`: episodes whose peak |side slip| passes SPIN_SIDE_SLIP_RAD, from the
    CAV's vehicle state, closed at the episode's last step (time out or collision)."""
    from types import SimpleNamespace

    from pipeline.evaluation import SPIN_SIDE_SLIP_RAD, SideSlip, side_slip_metrics

    tracker = SideSlip()
    env = SimpleNamespace(max_steps=3, collision=None, steps=0, vehicle=SimpleNamespace(dynamics=SimpleNamespace(beta=0.0)))
    for episode in ([0.01, -0.4, 0.02], [0.0, 0.1, 0.05], [-0.2]):  # spins; stable; spins, then crashes
        for k, beta in enumerate(episode):
            env.steps, env.vehicle.dynamics.beta = k + 1, beta
            env.collision = "road_edge" if len(episode) == 1 else None
            tracker.on_step(env, None, 4)
    assert tracker.per_episode == [0.4, 0.1, 0.2]
    assert side_slip_metrics(tracker.per_episode) == {"cav_peak_side_slip_rad": 0.4, "cav_spin_episodes": 2}
    assert 0.1 < SPIN_SIDE_SLIP_RAD < 0.2
