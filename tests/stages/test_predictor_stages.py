import json

import pytest

from pipeline.data.buffer import read_buffer
from pipeline.predictors import ArtifactError, load_pair
from stages import train_predictors, warmup_collect

TRAIN_KEYS = {
    "cav_val_mse",
    "hdv_val_mse",
    "cav_pos_rmse_1step_m",
    "hdv_pos_rmse_1step_m",
    "cav_pos_err_10step_m",
    "hdv_pos_err_10step_m",
}


def test_warmup_then_train_end_to_end(tiny, tmp_path):
    m = warmup_collect.run(tiny("warmup_collect", "episodes=4", run="warm", tracking=True))
    buffer = read_buffer(tmp_path / "data" / "warmup.parquet")
    assert buffer["episode"].nunique() == 4
    assert json.loads((tmp_path / "warm" / "metrics.json").read_text())["episodes"] == 4

    m = train_predictors.run(tiny("train_predictors", "predictor.epochs=3", run="train", tracking=True))
    assert TRAIN_KEYS <= set(m)
    assert TRAIN_KEYS <= set(json.loads((tmp_path / "train" / "metrics.json").read_text()))
    for fig in ("training_curves.png", "prediction_examples.png"):
        assert (tmp_path / "train" / fig).stat().st_size > 10_000
    cav, hdv = load_pair(tmp_path / "outputs" / "models" / "linreg", window=5)
    assert cav.uses_controls and not hdv.uses_controls

    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    runs = mlflow.search_runs(experiment_names=["crash-avoidance"])
    assert set(runs["tags.stage"]) == {"warmup_collect", "train_predictors"}
    train_run = runs[runs["tags.stage"] == "train_predictors"].iloc[0]
    assert train_run["metrics.cav_pos_rmse_1step_m"] == pytest.approx(m["cav_pos_rmse_1step_m"])
    history = mlflow.tracking.MlflowClient().get_metric_history(train_run["run_id"], "cav_val_loss")
    assert len(history) == 3  # one point per epoch


@pytest.mark.parametrize("predictor", [["predictor=fcn"], ["predictor=ensemble", "predictor.base=fcn", "predictor.members=2", "predictor.probabilistic=true"]])
def test_the_rollout_loss_reaches_the_stage_and_trains_another_pair(tiny, tmp_path, predictor):
    """`predictor.loss_steps` is the stage's: the pair it publishes differs from the one-step
    pair on the same buffer and seed, and its validation metrics are numbers."""
    import math

    import torch

    warmup_collect.run(tiny("warmup_collect", "episodes=3"))
    kind = "fcn" if predictor == ["predictor=fcn"] else "ensemble-fcn"
    weights = {}
    for steps in (1, 4):
        folder = tmp_path / "outputs" / "models" / f"k{steps}"
        m = train_predictors.run(tiny("train_predictors", *predictor, "predictor.epochs=2", f"predictor.loss_steps={steps}", f"predictor.artifact={folder}"))
        assert all(math.isfinite(m[key]) for key in TRAIN_KEYS if isinstance(m.get(key), float))
        cav, _ = load_pair(folder, window=5, kind=kind)
        weights[steps] = torch.cat([v.flatten() for v in cav.net.state_dict().values()])
    assert not torch.equal(weights[1], weights[4])


def test_train_without_buffer_names_the_file_and_stage(tiny, tmp_path):
    with pytest.raises(Exception, match=r"warmup\.parquet.*warmup_collect"):
        train_predictors.run(tiny("train_predictors"))
    assert not (tmp_path / "outputs" / "models").exists()


def test_artifact_from_another_window_is_refused(tiny, tmp_path):
    warmup_collect.run(tiny("warmup_collect", "episodes=3"))
    train_predictors.run(tiny("train_predictors", "predictor.epochs=1"))
    with pytest.raises(ArtifactError, match="window"):
        load_pair(tmp_path / "outputs" / "models" / "linreg", window=3)


def test_bad_config_fails_before_any_work(tiny, tmp_path):
    from pipeline.errors import ConfigError

    with pytest.raises(ConfigError, match="^episodes: must be positive"):  # the key given, not a group's copy of it
        warmup_collect.run(tiny("warmup_collect", "episodes=-2"))
    with pytest.raises(ConfigError, match="^seed: must be >= 0"):
        warmup_collect.run(tiny("warmup_collect", "seed=-1"))
    assert not (tmp_path / "data").exists() and not (tmp_path / "run").exists()


def test_a_layer_too_wide_for_a_cpu_run_is_refused_before_any_work(tiny, tmp_path):
    from pipeline.errors import ConfigError

    with pytest.raises(ConfigError, match=r"hidden: must be at most 8192"):
        train_predictors.run(tiny("train_predictors", "predictor=fcn", "predictor.net.hidden=1000000000"))
    with pytest.raises(ConfigError, match=r"^window: must be at most 100"):
        train_predictors.run(tiny("train_predictors", "window=10000000"))
    assert not (tmp_path / "outputs" / "models").exists()


def test_an_output_of_the_wrong_kind_is_refused_before_any_work(tiny, trained, monkeypatch):
    """A warm-up buffer path that is a folder, or a model folder path that is a file, could never
    be replaced: refused naming the key before any episode or epoch, the old contents untouched."""
    from pipeline.io import OutputError

    (trained / "taken").mkdir()
    with pytest.raises(OutputError, match=r"^paths\.warmup_buffer: .*taken is a folder, expected a file"):
        warmup_collect.run(tiny("warmup_collect", f"paths.warmup_buffer={trained / 'taken'}", "episodes=50"))
    (trained / "model-file").write_text("keep me")
    monkeypatch.setattr(train_predictors, "fit_agents", lambda *a, **k: pytest.fail("trained before the output was checked"))
    with pytest.raises(OutputError, match=r"^predictor\.artifact: .*model-file is a file, expected a folder"):
        train_predictors.run(tiny("train_predictors", f"predictor.artifact={trained / 'model-file'}"))
    assert (trained / "model-file").read_text() == "keep me" and not list((trained / "taken").iterdir())
