"""train_peer end to end on a tiny budget: a tracked run with its learning curve, a published
policy that plan_eval (planner=sb3) drives with, bad input refused before any work, and no
partial output after a failure at any publish."""

import hashlib
import json

import pytest

import pipeline.io
from pipeline.config import validate
from pipeline.errors import ConfigError
from pipeline.predictors import ArtifactError
from stages import plan_eval, train_peer

TINY = {
    "ppo": ["peer=ppo", "peer.env_steps=128", "peer.n_envs=2", "peer.hyper.n_steps=32", "peer.hyper.batch_size=32",
            "peer.hyper.n_epochs=1", "peer.curve_every_steps=32", "peer.curve_window=5", "peer.policy.net_arch=[16]"],
    "qrdqn": ["peer=qrdqn", "peer.env_steps=64", "peer.n_envs=2", "peer.hyper.learning_starts=16", "peer.hyper.buffer_size=500",
              "peer.hyper.batch_size=16", "peer.policy.net_arch=[16]", "peer.policy.n_quantiles=5"],
    "dqn": ["peer=dqn", "peer.env_steps=128", "peer.n_envs=2", "peer.hyper.learning_starts=32", "peer.hyper.buffer_size=500",
            "peer.hyper.batch_size=16", "peer.curve_every_steps=32", "peer.policy.net_arch=[16]"],
}  # fmt: skip


def mlflow_client(tmp_path):
    from mlflow.tracking import MlflowClient

    return MlflowClient(f"sqlite:///{tmp_path}/outputs/mlflow.db")


def test_a_tracked_training_run_logs_its_curve_and_publishes_a_policy_that_plan_eval_drives_with(tiny, tmp_path):
    m = train_peer.run(tiny("train_peer", *TINY["ppo"], "speed=25", "peer.reward=ttc", tracking=True, run="train"))
    assert m["env_steps"] >= 128 and m["env_steps_per_s"] > 0 and m["train_episodes"] > 0
    folder = tmp_path / "outputs" / "models" / "peers" / "ppo-ttc-v25.0-steps128-seed0"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["policy_id"] == m["policy_id"] and manifest["trained"]["env_steps"] == m["env_steps"]
    assert manifest["files"]["policy.pt"] == hashlib.sha256((folder / "policy.pt").read_bytes()).hexdigest()
    client = mlflow_client(tmp_path)
    run = client.get_run(m["mlflow_run_id"])
    assert run.data.params["peer.algorithm"] == "ppo" and run.data.params["peer.reward"] == "ttc"
    curve = client.get_metric_history(run.info.run_id, "train_success_rate")
    steps = [p.step for p in curve]
    assert len(curve) >= 2 and steps == sorted(steps) and steps[-1] == m["env_steps"]
    artifacts = {f.path for f in client.list_artifacts(run.info.run_id)} | {f.path for f in client.list_artifacts(run.info.run_id, "policy")}
    assert {"policy/manifest.json", "policy/policy.pt", "learning_curve.csv"} <= artifacts
    lines = (tmp_path / "train" / "learning_curve.csv").read_text().splitlines()
    assert lines[0].startswith("env_steps,episodes,success_rate") and len(lines) == len(curve) + 1

    e = plan_eval.run(tiny("plan_eval", "planner=sb3", "peer=ppo", "peer.env_steps=128", "peer.reward=ttc", "peer.seed=0",
                           "speed=25", "seed=1", "episodes=2", tracking=True, run="eval"))  # fmt: skip
    assert e["episodes"] == 2 and e["decisions"] > 0 and "model_evaluations_per_decision" not in e
    (evaluated,) = client.search_runs([run.info.experiment_id], "tags.stage = 'plan_eval'")
    assert evaluated.data.params["model.policy_id"] == m["policy_id"]
    assert evaluated.info.run_name.endswith("sb3/ppo-ttc-v25.0-steps128-seed0")


def test_the_planner_takes_the_actions_the_trained_model_takes(tiny, tmp_path):
    """The same view in training and in plan_eval: an episode driven by the saved policy through
    plan_eval's episode loop is action for action the trained model's own greedy episode."""
    from pipeline.collect import run_episodes
    from pipeline.peers.artifact import save_policy
    from pipeline.peers.envs import make_env
    from pipeline.peers.policy import SB3Policy
    from pipeline.peers.training import build_model

    app = validate(tiny("train_peer", *TINY["dqn"], "speed=25", "scenario.traffic_vehicles=3"))
    model, view = build_model(app)
    model.learn(128)
    save_policy(model.policy, tmp_path / "p", algorithm="dqn", arch=app.peer.policy, view=view, trained={})
    seed = 123
    env = make_env(app.scenario, view, iter([seed]), "sparse")
    obs, _ = env.reset()
    reference = []
    while True:
        action = int(model.predict(obs, deterministic=True)[0])
        reference.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    policy = SB3Policy(str(tmp_path / "p"))
    taken = []
    real_act = policy.act
    policy.act = lambda env, obs: taken.append(real_act(env, obs)) or taken[-1]
    run_episodes(app.scenario, policy, [seed])
    assert len(set(reference)) >= 2  # the policy's action depends on what it sees, so the comparison can fail
    assert taken == reference


@pytest.mark.parametrize("algorithm", sorted(TINY))
def test_every_algorithm_trains_publishes_and_drives(tiny, tmp_path, algorithm):
    m = train_peer.run(tiny("train_peer", *TINY[algorithm], run="train"))
    assert m["algorithm"] == algorithm and m["env_steps"] >= 64
    e = plan_eval.run(tiny("plan_eval", "planner=sb3", *TINY[algorithm][:2], "peer.seed=0", "seed=1", "episodes=1", run="eval"))
    assert e["episodes"] == 1 and e["decisions"] > 0


def test_training_writes_nothing_outside_its_run(tiny, tmp_path, monkeypatch):
    """SB3's own logger makes a `SB3-<date>` folder in the temp dir for every training run."""
    import tempfile

    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    train_peer.run(tiny("train_peer", *TINY["ppo"], run="train"))
    assert list(scratch.glob("SB3-*")) == []


@pytest.mark.parametrize(
    "override, message",
    [
        ("peer.seed=3", "^peer.seed: train_peer trains with the top-level seed"),
        ("+peer.hyper.n_step=64", r"^peer\.hyper\.n_step: unknown key .*did you mean `peer\.hyper\.n_steps`"),
        ("+peer.hyper.clip_range={a: 1}", r"^peer\.hyper\.clip_range: must be a number"),
        ("peer.hyper.learning_rate=abc", r"^peer\.hyper\.learning_rate: must be a number, got 'abc'"),
        ("peer.hyper.learning_rate=-1", r"^peer\.hyper\.learning_rate: must be positive"),
        ("peer.hyper.gamma=5", r"^peer\.hyper\.gamma: must lie in \[0, 1\]"),
        ("peer.hyper.n_steps=0", r"^peer\.hyper\.n_steps: must be >= 1"),
    ],
)
def test_bad_training_input_is_refused_before_any_work_naming_the_key(tiny, tmp_path, override, message):
    with pytest.raises(ConfigError, match=message):
        train_peer.run(tiny("train_peer", *TINY["ppo"], override))
    assert not (tmp_path / "run" / "metrics.json").exists() and not (tmp_path / "outputs" / "models").exists()


@pytest.mark.parametrize(
    "override, key",
    [("peer.reward=dense", "peer.reward"), ("peer.algorithm=a2c", "peer.algorithm"), ("peer.env_steps=0", "peer.env_steps"),
     ("peer.policy.net_arch=[0]", "peer.policy.net_arch"), ("peer.vehicles=0", "peer.vehicles"),
     ("+peer.cost.lamda=1", "peer.cost.lamda")],
)  # fmt: skip
def test_bad_peer_keys_fail_validation_naming_the_key(tiny, override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        validate(tiny("train_peer", override))


def test_plan_eval_with_a_policy_that_was_never_trained_names_the_folder_before_any_episode(tiny, tmp_path):
    with pytest.raises(ArtifactError, match="ppo-sparse-v20.0-steps777-seed0: no such policy folder.*train_peer"):
        plan_eval.run(tiny("plan_eval", "planner=sb3", "peer.env_steps=777", "episodes=1"))
    assert not (tmp_path / "run" / "metrics.json").exists()


def test_a_failure_at_each_publish_of_train_peer_leaves_previous_outputs_whole(tiny, tmp_path, monkeypatch):
    from pipeline.peers.artifact import load_policy

    overrides = [*TINY["ppo"], "peer.env_steps=64", "peer.hyper.n_steps=32"]
    real, calls = pipeline.io._commit, []

    def counting(tmp, target, *, exclusive):
        calls.append(target)
        return real(tmp, target, exclusive=exclusive)

    monkeypatch.setattr(pipeline.io, "_commit", counting)
    train_peer.run(tiny("train_peer", *overrides, run="first"))
    folder = tmp_path / "outputs" / "models" / "peers" / "ppo-sparse-v20.0-steps64-seed0"
    policy_publish = calls.index(folder) + 1
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    for n in range(1, len(calls) + 1):
        count = []

        def failing(tmp, target, *, exclusive, n=n, count=count):
            count.append(target)
            if len(count) == n:
                raise OSError(f"injected failure at publish #{n}")
            return real(tmp, target, exclusive=exclusive)

        monkeypatch.setattr(pipeline.io, "_commit", failing)
        with pytest.raises(OSError, match="injected"):
            train_peer.run(tiny("train_peer", *overrides, run=f"fail{n}"))
        if n <= policy_publish:  # failed before the new policy was visible: the old one, byte for byte
            assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
        load_policy(folder)  # after: the new policy, whole (its manifest matches its weights)
        assert not (tmp_path / f"fail{n}" / "metrics.json").exists()
        assert not list(tmp_path.rglob("*.tmp"))
