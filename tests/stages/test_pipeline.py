"""The pipeline as users drive it: retrain, a parallel Hydra multirun tracked in MLflow, the report, dvc repro."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from stages import plan_eval, report, retrain

REPO = Path(__file__).resolve().parents[2]




def test_retrain_reports_before_and_after_and_keeps_the_old_model(tiny, trained):
    tmp_path = trained
    plan_eval.run(tiny("plan_eval", "episodes=2", "n=5", run="eval"))
    old = (tmp_path / "outputs/models/linreg/cav.pt").read_bytes()
    m = retrain.run(tiny("retrain", "retrain.epochs=2", "retrain.eval_episodes=2", run="retrain"))
    for key in ("success_rate_before", "success_rate_after", "before_cav_pos_rmse_1step_m", "after_cav_pos_rmse_1step_m",
                "before_hdv_val_mse", "after_hdv_val_mse", "change_cav_pos_err_10step_m"):  # fmt: skip
        assert key in m, key
    assert m["merged_episodes"] == 4 + 2
    assert (tmp_path / "outputs/models/linreg/cav.pt").read_bytes() == old  # never overwritten
    assert Path(m["artifact_after"]) == tmp_path / "outputs/models/linreg-retrained"
    m2 = retrain.run(tiny("retrain", "retrain.epochs=1", "retrain.eval_episodes=0", "retrain.from_scratch=true", run="retrain2"))
    assert Path(m2["artifact_after"]) == tmp_path / "outputs/models/linreg-retrained-2"
    assert m2["success_rate_before"] is None and m2["success_rate_after"] is None  # 0: success not measured
    assert m2["after_cav_pos_rmse_1step_m"] > 0  # the prediction errors still are
    assert "not measured" in retrain._summary(m2)
    assert (tmp_path / "outputs/models/linreg-retrained/hdv.pt").exists()


def test_retrain_rounds_collect_at_their_own_seeds_and_refit_on_everything(tiny, trained):
    tmp_path = trained
    rounds = ["retrain.rounds=2", "retrain.collect_episodes=2", "retrain.collect_speeds=[15,25]", "retrain.jobs=2",
              "retrain.epochs=1", "retrain.eval_episodes=0", "planner=noop"]  # fmt: skip
    m = retrain.run(tiny("retrain", *rounds, run="rounds"))
    experience = sorted(p.name for p in (tmp_path / "data/experience").glob("*.parquet"))
    assert experience == ["round-1-v15.parquet", "round-1-v25.parquet", "round-2-v15.parquet", "round-2-v25.parquet"]
    assert m["rounds"] == 2 and m["experience_files"] == 4 and m["merged_episodes"] == 4 + 2 * 2 * 2
    assert (tmp_path / "rounds/rounds/round-1/manifest.json").exists()  # the intermediate pair, in the run folder
    assert Path(m["artifact_after"]) == tmp_path / "outputs/models/linreg-retrained"
    from pipeline.data.buffer import read_buffer

    frame = read_buffer(tmp_path / "data/experience/round-2-v25.parquet", made_by="retrain")
    assert sorted(frame["episode"].unique()) == [0, 1]  # the two workers' shares, numbered on
    from pipeline.collect import episode_seeds

    assert episode_seeds(100 + 2, 1)[0] not in episode_seeds(0, 1000)  # round 2's seed is no evaluation seed
    old_id = json.loads((tmp_path / "outputs/models/linreg-retrained/manifest.json").read_text())["pair_id"]
    again = retrain.run(tiny("retrain", *rounds, "retrain.rounds=1", "retrain.jobs=1", "retrain.collect_episodes=1",
                             "retrain.epochs=2", "retrain.replace=true", run="again"))  # fmt: skip
    assert Path(again["artifact_after"]) == tmp_path / "outputs/models/linreg-retrained"  # swapped in, not -2
    assert json.loads((tmp_path / "outputs/models/linreg-retrained/manifest.json").read_text())["pair_id"] != old_id


@pytest.mark.parametrize("override, key", [("retrain.collect_speeds=[]", "retrain.collect_speeds"),
                                           ("retrain.collect_speeds=[20,-5]", "retrain.collect_speeds"),
                                           ("retrain.rounds=-1", "retrain.rounds"), ("retrain.jobs=0", "retrain.jobs")])
def test_bad_retraining_rounds_are_refused_naming_the_key(tiny, override, key):
    from pipeline.config import validate
    from pipeline.errors import ConfigError

    with pytest.raises(ConfigError, match="^" + key.replace(".", r"\.")):
        validate(tiny("retrain", override))


def test_retrain_without_experience_names_the_folder_and_stage(tiny, trained):
    with pytest.raises(Exception, match=r"experience.*plan_eval"):
        retrain.run(tiny("retrain"))


def run_sweep(tmp_path: Path, *overrides: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MLFLOW_")}
    cmd = [sys.executable, "-m", "stages.plan_eval", "-m", "predictor=linreg", f"paths.data_dir={tmp_path}/data",
           f"paths.output_dir={tmp_path}/outputs", f"hydra.sweep.dir={tmp_path}/sweep", *overrides]  # fmt: skip
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)


def test_a_run_keeps_the_name_of_the_pair_folder_it_evaluates_from_its_first_log_line_to_its_last(trained):
    tmp_path = trained
    shutil.copytree(tmp_path / "outputs/models/linreg", tmp_path / "outputs/models/linreg-retrained")
    env = {k: v for k, v in os.environ.items() if not k.startswith("MLFLOW_")}
    cmd = [sys.executable, "-m", "stages.plan_eval", "predictor=linreg", "episodes=1", "n=5", "tracking.enabled=false",
           f"paths.data_dir={tmp_path}/data", f"paths.output_dir={tmp_path}/outputs", f"paths.run_dir={tmp_path}/eval",
           f"predictor.artifact={tmp_path}/outputs/models/linreg-retrained"]  # fmt: skip
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    name = json.loads((tmp_path / "eval/run_info.json").read_text())["run_name"]
    assert name.endswith("/linreg-retrained"), name  # not the kind's default folder, `linreg`
    log = proc.stdout + proc.stderr
    assert f"{name}: inputs checked" in log and f"{name}: success " in log, log[-3000:]


def test_parallel_multirun_tracks_one_parent_and_four_children_then_reports(tiny, trained):
    tmp_path = trained
    assert not (tmp_path / "outputs/mlflow.db").exists()  # a brand-new database
    proc = run_sweep(tmp_path, "speed=15,20", "n=5,10", "episodes=2", "h=2")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Joblib.Parallel(n_jobs=2" in proc.stdout + proc.stderr  # the parallel launcher ran it

    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    exps = [e for e in mlflow.search_experiments() if "-sweep/" in e.name]
    assert len(exps) == 1
    runs = mlflow.search_runs(experiment_ids=[exps[0].experiment_id])
    parents = runs[runs["tags.mlflow.parentRunId"].isna()]
    children = runs[runs["tags.mlflow.parentRunId"].notna()]
    assert len(parents) == 1 and len(children) == 4
    assert set(children["tags.mlflow.parentRunId"]) == {parents.iloc[0]["run_id"]}
    assert children["metrics.success_rate"].notna().all()
    assert set(zip(children["params.speed"], children["params.n"])) == {("15.0", "5"), ("15.0", "10"), ("20.0", "5"), ("20.0", "10")}
    for col in ("params.planner", "params.predictor", "params.family", "params.seed", "params.episodes", "params.h"):
        assert children[col].notna().all(), col
    for job in range(4):
        assert json.loads((tmp_path / "sweep" / str(job) / "metrics.json").read_text())["episodes"] == 2

    # the report builds from MLflow alone
    m = report.run(tiny("report", run="report", tracking=True))
    assert m["jobs"] == 4 and m["cells"] == 4
    for name in ("success_heatmaps.png", "success_lines.png", "success.csv", "success.md"):
        assert (tmp_path / "report" / name).stat().st_size > 100, name
    assert "authors" in (tmp_path / "report" / "success.md").read_text()
    artifacts = mlflow.tracking.MlflowClient().list_artifacts(parents.iloc[0]["run_id"], "report")
    assert {Path(a.path).name for a in artifacts} >= {"success_heatmaps.png", "success.csv", "success.md"}
    assert m["page"] is None and not (tmp_path / "results").exists()  # published only when asked

    # ... and publishes the same tables as a results page, with its heatmaps beside it
    m = report.run(tiny("report", "report.page=grid", f"report.results_dir={tmp_path}/results", run="report2", tracking=True))
    page = (tmp_path / "results" / "grid.md").read_text()
    assert m["page"] == str(tmp_path / "results" / "grid.md")
    assert "- Generated by: `python -m stages.report report.experiment=" in page and "- Episodes: 8 episodes over 4 jobs" in page
    assert (tmp_path / "report" / "success.md").read_text().split("\n\n", 2)[2] in page  # the same tables
    assert (tmp_path / "results" / "grid_heatmaps.png").stat().st_size > 100
    with pytest.raises(Exception, match="report.page"):
        report.run(tiny("report", "report.page=../grid", run="report3", tracking=True))


def test_report_without_a_sweep_says_so(tiny, tmp_path):
    with pytest.raises(Exception, match="report.experiment"):
        report.run(tiny("report", tracking=True))


@pytest.mark.slow
def test_dvc_repro_runs_all_stages_then_is_a_no_op(tmp_path):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
    tiny = {
        "conf/warmup_collect.yaml": ("episodes: 50", "episodes: 4"),
        "conf/plan_eval.yaml": ("episodes: 20", "episodes: 2"),
        "conf/config.yaml": ("episodes: 20 ", "episodes: 2 "),
        "conf/predictor/linreg.yaml": ("epochs: 100", "epochs: 2"),
        "conf/retrain.yaml": ("epochs: 30", "epochs: 2"),
    }
    for rel, (old, new) in tiny.items():
        path = clone / rel
        text = path.read_text()
        assert old in text, (rel, old)
        path.write_text(text.replace(old, new))
    env = {k: v for k, v in os.environ.items() if not k.startswith("MLFLOW_")}
    first = subprocess.run(["dvc", "repro"], cwd=clone, env=env, capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    for stage in ("warmup_collect", "train_predictors", "plan_eval", "retrain", "plan_eval_retrained"):
        assert (clone / "outputs/dvc" / stage / "metrics.json").exists(), stage
    second = subprocess.run(["dvc", "repro"], cwd=clone, env=env, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0
    assert "Running stage" not in second.stdout
    # one param: only the stages that read it rerun
    path = clone / "conf/plan_eval.yaml"
    path.write_text(path.read_text().replace("episodes: 2", "episodes: 3"))
    third = subprocess.run(["dvc", "repro"], cwd=clone, env=env, capture_output=True, text=True, timeout=600)
    assert third.returncode == 0
    assert "Running stage 'plan_eval'" in third.stdout
    assert "Running stage 'warmup_collect'" not in third.stdout and "Running stage 'train_predictors'" not in third.stdout
    shutil.rmtree(clone, ignore_errors=True)


@pytest.mark.slow
def test_a_fresh_clone_reproduces_the_committed_dvc_lock(tmp_path):
    """The committed dvc.lock matches the committed code, and outputs carry no absolute path:
    `dvc repro` in a clone at another path changes nothing in dvc.lock. Metrics are numbers."""
    clone = tmp_path / "elsewhere" / "clone"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith("MLFLOW_")}
    proc = subprocess.run(["dvc", "repro"], cwd=clone, env=env, capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    status = subprocess.run(["git", "status", "--porcelain", "--", "dvc.lock"], cwd=clone, capture_output=True, text=True)
    diff = subprocess.run(["git", "diff", "--", "dvc.lock"], cwd=clone, capture_output=True, text=True).stdout
    assert status.stdout == "", diff[:3000]
    shown = subprocess.run(["dvc", "metrics", "show", "--json"], cwd=clone, env=env, capture_output=True, text=True)
    metrics = json.loads(shown.stdout)
    values = [v for run in metrics.values() for f in run["data"].values() for v in f["data"].values()]
    assert values and all(v is None or isinstance(v, (int, float)) for v in values)
    shutil.rmtree(clone, ignore_errors=True)


def _dvc_status(clone: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MLFLOW_")}
    proc = subprocess.run(["dvc", "status", "--json"], cwd=clone, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout or "{}")


def _changed_deps(status: dict, stage: str) -> dict:
    return next((entry["changed deps"] for entry in status.get(stage, []) if "changed deps" in entry), {})


def test_dvc_sees_a_cost_parameter_and_keeps_upstream_stages_cached_for_planner_code(tmp_path):
    """A cost parameter in conf/ makes `dvc status` report plan_eval (and the
    stages after it) changed; a change in a planner-only file leaves warmup_collect and
    train_predictors as they were. (Needs the committed dvc.lock to be current.)"""
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
    before = _dvc_status(clone)

    cost = clone / "conf/planner/cost/ttc.yaml"
    cost.write_text(cost.read_text().replace("t_safe_s: 5.0", "t_safe_s: 6.0", 1))
    after = _dvc_status(clone)
    for stage in ("plan_eval", "retrain", "plan_eval_retrained"):
        assert _changed_deps(after, stage).get("conf/planner/cost/ttc.yaml") == {"terms": "modified"}, stage  # DVC names the top-level key
    for stage in ("warmup_collect", "train_predictors"):
        assert after.get(stage) == before.get(stage), stage
    subprocess.run(["git", "checkout", "-q", "--", "conf"], cwd=clone, check=True)

    optimizers = clone / "pipeline/planning/optimizers.py"
    optimizers.write_text(optimizers.read_text() + "\n# a planner-only change\n")
    after = _dvc_status(clone)
    assert _changed_deps(after, "plan_eval").get("pipeline/planning") == "modified"
    for stage in ("warmup_collect", "train_predictors"):
        assert after.get(stage) == before.get(stage), stage
    shutil.rmtree(clone, ignore_errors=True)


def test_dvc_keeps_the_previous_warm_up_and_pairs_while_a_stage_reruns():
    """DVC deletes a stage's outputs before running it unless they persist; the warm-up buffer
    and the model pairs persist (the stages replace them atomically), so an interrupted
    `dvc repro` keeps the previous ones. The retrained pair is swapped in at its own name."""
    import yaml

    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    persistent = {next(iter(o)) for s in stages.values() for o in s.get("outs", []) if isinstance(o, dict) and next(iter(o.values())).get("persist")}
    assert {"data/warmup.parquet", "outputs/models/fcn", "outputs/models/linreg", "outputs/models/fcn-retrained"} <= persistent
    assert "retrain.replace=true" in stages["retrain"]["cmd"]


def test_every_stage_has_its_console_script():
    """README: every stage is `python -m stages.<name>` or `cav-<name>`."""
    import tomllib

    root = Path(__file__).resolve().parents[2]
    scripts = tomllib.loads((root / "pyproject.toml").read_text())["project"]["scripts"]
    stages = sorted(p.stem for p in (root / "stages").glob("*.py") if "\nmain = main_of(" in p.read_text())
    assert len(stages) >= 8
    for stage in stages:
        assert scripts.get("cav-" + stage.replace("_", "-")) == f"stages.{stage}:main", stage
