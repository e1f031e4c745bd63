"""train_value end to end on a tiny buffer, and plan_eval driving with the value it published."""

import json
from pathlib import Path

import pytest

from pipeline.errors import ConfigError
from pipeline.predictors.artifact import ArtifactError
from pipeline.value.model import MANIFEST, WEIGHTS, load_value
from stages import plan_eval, train_value

QUICK = ["value.epochs=2", "value.members=2", "value.hidden=8"]


@pytest.mark.parametrize("kind, actions", [("mc", 1), ("fitted_q", 9)])
def test_train_value_publishes_a_value_that_plan_eval_drives_with(tiny, trained, kind, actions):
    plan_eval.run(tiny("plan_eval", "episodes=2", "n=5", "h=2", run="experience"))  # planning experience to learn from
    metrics = train_value.run(tiny("train_value", *QUICK, f"value.kind={kind}", "value.iterations=2", run="value"))
    folder = Path(metrics["artifact"])
    assert folder == trained / "outputs/models/value" and sorted(p.name for p in folder.iterdir()) == [MANIFEST, WEIGHTS]
    assert metrics["buffers"] == 2 and metrics["train_episodes"] + metrics["val_episodes"] == 6
    assert json.loads((trained / "value/metrics.json").read_text())["val_rows"] == metrics["val_rows"] > 0
    assert load_value(folder).members == 2 and load_value(folder).actions == actions
    run = plan_eval.run(tiny("plan_eval", "episodes=1", "n=5", "h=2", "+planner/terminal_value=learned", "planner.terminal_value.weight=0.5",
                             run="with-value"))  # fmt: skip
    assert run["episodes"] == 1
    resolved = (trained / "with-value/config.resolved.yaml").read_text()
    assert "terminal_value:" in resolved and str(folder) in resolved


def test_plan_eval_refuses_a_missing_value_before_any_episode(tiny, trained):
    with pytest.raises(ArtifactError, match=r"nowhere: no such value folder .*train_value"):
        plan_eval.run(tiny("plan_eval", "episodes=1", "+planner/terminal_value=learned", f"value.artifact={trained}/nowhere", run="no-value"))
    assert not list((trained / "data").glob("experience/*.parquet"))


def test_bad_value_settings_are_named_before_any_work(tiny, trained):
    with pytest.raises(ConfigError, match=r"value.discount: must lie in \(0, 1\)"):
        train_value.run(tiny("train_value", "value.discount=1.5"))
    with pytest.raises(ConfigError, match=r"value.kind: must be one of"):
        train_value.run(tiny("train_value", "value.kind=td"))
    with pytest.raises(ConfigError, match="planner: brake has no `cost` node"):
        train_value.run(tiny("train_value", "planner=brake"))
    with pytest.raises(ConfigError, match="value.experience: value.warmup and value.experience are both false"):
        train_value.run(tiny("train_value", "value.warmup=false", "value.experience=false"))


def test_the_value_learns_from_the_warm_up_alone_when_told(tiny, trained):
    plan_eval.run(tiny("plan_eval", "episodes=2", "n=5", "h=2", run="experience"))
    metrics = train_value.run(tiny("train_value", *QUICK, "value.experience=false", run="value"))
    assert metrics["buffers"] == 1 and metrics["train_episodes"] + metrics["val_episodes"] == 4
