"""Honesty at the horizon's end: the value the pipeline learns (warm-up, the fcn pair, one round
of planning experience: the DVC pipeline's chain, on its defaults) ranks the remaining cost of
held-out episodes' states as they realised it."""

import pytest

from tests.conftest import compose

TARGET_RHO = 0.7  # Spearman's rho of predicted against realised remaining cost


@pytest.mark.slow
def test_the_learned_value_ranks_held_out_remaining_costs_with_spearman_rho_at_least_0_7(tmp_path, monkeypatch):
    from stages import retrain, train_predictors, train_value, warmup_collect

    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    base = [f"paths.data_dir={tmp_path}/data", f"paths.output_dir={tmp_path}/outputs", "tracking.enabled=false"]

    def stage(name, run, *overrides):
        return compose(name, base + [f"paths.run_dir={tmp_path}/{run}", *overrides])

    warmup_collect.run(stage("warmup_collect", "warmup"))
    train_predictors.run(stage("train_predictors", "train"))
    retrain.run(stage("retrain", "retrain", "retrain.eval_episodes=0", "retrain.replace=true"))
    metrics = train_value.run(stage("train_value", "value"))
    assert metrics["val_episodes"] >= 20 and metrics["val_rows"] >= 1000  # whole episodes no member trained on
    assert metrics["val_spearman_rho"] >= TARGET_RHO, metrics
