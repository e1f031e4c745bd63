"""One owner per output: sweeps and stages claim what they publish, parallel jobs publish apart,
every run of a sweep ends, and a grid with no jobs is refused before anything starts."""

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.io import FolderInUse, claim
from pipeline.sweep import MlflowSweepCallback
from pipeline.tracking import Tracker
from tests.test_reliability import REPO, clean_env, runs_of, stage_cmd


def error_lines(stderr: str) -> list[str]:
    noise = ("it/s]", "%|", " INFO mlflow", "Warning", "warnings.warn")
    return [ln for ln in stderr.splitlines() if ln.strip() and not any(n in ln for n in noise)]


def test_a_grid_with_no_jobs_is_refused_in_one_line(tmp_path):
    cmd = stage_cmd(tmp_path, "plan_eval", "planner=noop", "speed=range(0)", f"hydra.sweep.dir={tmp_path}/sweep", multirun=True)
    proc = subprocess.run(cmd, cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert error_lines(proc.stderr) == ["error: speed=range(0): the grid has no jobs; give each swept key at least one value"]
    assert not (tmp_path / "outputs" / "mlflow.db").exists()  # refused before the tracking store was touched


def test_a_sweep_with_an_invalid_cell_is_refused_before_its_first_job(tmp_path):
    sweep = tmp_path / "sweep"
    cmd = stage_cmd(tmp_path, "plan_eval", "planner=noop", "speed=15,20", "episodes=1,0", f"hydra.sweep.dir={sweep}", multirun=True)
    proc = subprocess.run(cmd, cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert error_lines(proc.stderr) == ["error: sweep cell episodes=0: episodes: must be positive, got 0"], proc.stderr[-2000:]
    assert not sweep.exists() or not any(p.is_dir() for p in sweep.iterdir())  # no job ran
    assert not (tmp_path / "outputs" / "mlflow.db").exists()


def test_the_cell_check_passes_valid_sweeps_as_their_jobs_see_them(tmp_path):
    """A group sweep and a value only a launched job has (`${hydra:job.num}`) pass the check; the
    sweep is tracked under its parent run, each job with its own value. A group option that does
    not exist is refused before any job, naming the cell."""
    sweep = tmp_path / "sweep"
    cmd = stage_cmd(tmp_path, "plan_eval", "planner=noop,brake", "speed=15", "episodes=1", "seed=${hydra:job.num}",
                    f"hydra.sweep.dir={sweep}", multirun=True)  # fmt: skip
    proc = subprocess.run(cmd, cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "raised" not in proc.stderr  # no callback error turned into a warning
    runs = runs_of(tmp_path)
    children = runs[runs["tags.mlflow.parentRunId"].notna()]
    assert sorted(children["params.seed"]) == ["0", "1"] and len(runs) == 3
    typo = stage_cmd(tmp_path, "plan_eval", "planner=noop,typo", "episodes=1", f"hydra.sweep.dir={tmp_path}/typo", multirun=True)
    proc = subprocess.run(typo, cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert error_lines(proc.stderr) == ["error: sweep cell planner=typo: In 'config': Could not find 'planner/typo'"], proc.stderr[-2000:]


def test_a_second_live_sweep_into_the_same_folder_is_refused_naming_it(tmp_path):
    sweep = tmp_path / "sweep"
    with claim(sweep, "hydra.sweep.dir"):  # a live sweep owns the folder (this process)
        cmd = stage_cmd(tmp_path, "plan_eval", "planner=noop", "episodes=1", "speed=15,20", f"hydra.sweep.dir={sweep}", multirun=True)
        proc = subprocess.run(cmd, cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and lines[0].startswith(f"error: hydra.sweep.dir: {sweep} is in use by a running process"), proc.stderr[-2000:]
    assert not sweep.exists() or not any(sweep.iterdir())  # no job of the second sweep ran


def test_a_claim_is_refused_while_held_and_dies_with_its_process(tmp_path):
    folder = tmp_path / "models" / "fcn"
    holder = subprocess.Popen([sys.executable, "-c", f"from pipeline.io import claim; h = claim({str(folder)!r}, 'k'); print('held', flush=True); "
                               "import time; time.sleep(60)"], cwd=REPO, stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FolderInUse, match=rf"predictor.artifact: {folder} is in use by a running process {holder.pid} "):
            claim(folder, "predictor.artifact")
    finally:
        holder.kill()
        holder.wait()
    claim(folder, "predictor.artifact").close()  # a killed owner never blocks the next run
    assert not folder.exists()  # the lock sits beside the folder: its content is not touched


def test_a_job_run_left_running_is_closed_when_the_sweep_ends(tmp_path):
    tracker = Tracker(f"sqlite:///{tmp_path}/mlflow.db", "sweep-exp", str(tmp_path / "artifacts"))
    callback = MlflowSweepCallback()
    callback._exp_id = tracker.experiment_id()
    tracker.start("sweep", tags={"stage": "plan_eval-sweep"})
    callback._tracker, callback._closed, callback._expected = tracker, False, 2
    client = tracker.client()
    done = client.create_run(callback._exp_id, tags={"mlflow.parentRunId": tracker.run_id})
    client.set_terminated(done.info.run_id, "FINISHED")
    dead = client.create_run(callback._exp_id, tags={"mlflow.parentRunId": tracker.run_id})  # its worker was killed
    callback._close(interrupted=False)
    assert client.get_run(done.info.run_id).info.status == "FINISHED"
    dead_run = client.get_run(dead.info.run_id)
    assert dead_run.info.status == "FAILED" and "without closing" in dead_run.data.tags["ended_by"]
    parent = client.get_run(tracker.run_id)
    assert parent.info.status == "FAILED"
    assert (parent.data.tags["jobs_finished"], parent.data.tags["jobs_failed"]) == ("1", "1")


def test_parallel_training_jobs_publish_apart_and_each_run_records_its_own_pair(trained):
    buffer = trained / "data" / "warmup.parquet"
    cmd = stage_cmd(trained, "train_predictors", "predictor=linreg", "predictor.epochs=2", "seed=0,1", f"paths.warmup_buffer={buffer}",
                    f"hydra.sweep.dir={trained}/sweep", multirun=True)  # fmt: skip
    started = time.time()
    proc = subprocess.run(cmd, cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    models = trained / "outputs" / "models"
    published = {seed: json.loads((models / f"linreg-seed{seed}" / "manifest.json").read_text())["pair_id"] for seed in (0, 1)}
    assert published[0] != published[1]  # two seeds, two pairs, neither over the other
    assert (models / "linreg" / "manifest.json").stat().st_mtime < started  # the single-run folder is untouched
    runs = runs_of(trained)
    jobs = runs[runs["tags.mlflow.parentRunId"].notna()]
    recorded = {int(row["params.seed"]): row["params.model.pair_id"] for _, row in jobs.iterrows()}
    assert recorded == published


def test_a_training_run_refuses_a_model_folder_another_live_run_publishes(trained, tiny):
    from stages import train_predictors

    folder = trained / "outputs" / "models" / "linreg"
    with claim(folder, "predictor.artifact"):
        with pytest.raises(FolderInUse, match="predictor.artifact: .* is in use"):
            train_predictors.run(tiny("train_predictors", "predictor.epochs=2"))
    assert not Path(trained / "run").exists() or not (trained / "run" / "metrics.json").exists()


def test_a_rerun_into_the_same_sweep_folder_is_reported_alone(tiny, tmp_path):
    from stages import report

    for seed in (0, 1):  # e.g. `dvc repro` rerunning a sweep stage into its fixed folder
        cmd = stage_cmd(tmp_path, "plan_eval", "hydra/launcher=basic", "planner=noop", "episodes=1", "speed=15,20", f"seed={seed}",
                        f"hydra.sweep.dir={tmp_path}/sweep", multirun=True)  # fmt: skip
        proc = subprocess.run(cmd, cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-3000:]
    m = report.run(tiny("report", run="report", tracking=True))
    assert m["jobs"] == 2 and m["jobs_failed"] == 0  # the second sweep's two jobs, not four
    table = (tmp_path / "report" / "success.csv").read_text()
    assert "2 finished job(s)" in (tmp_path / "report" / "success.md").read_text(), table


def test_sweeps_of_several_folders_share_one_experiment_when_told(tiny, tmp_path):
    """The main job's rows: every plan_eval sweep of dvc.yaml logs into one experiment
    (tracking.sweep_experiment), each job a child of its own sweep, and a report keeps them all."""
    from stages import report

    for planner in ("noop", "brake"):
        cmd = stage_cmd(tmp_path, "plan_eval", "hydra/launcher=basic", f"planner={planner}", "episodes=1", "speed=15,20",
                        f"hydra.sweep.dir={tmp_path}/sweep-{planner}", "tracking.sweep_experiment=shared", multirun=True)  # fmt: skip
        proc = subprocess.run(cmd, cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-3000:]
    runs = runs_of(tmp_path)
    parents = runs[runs["tags.mlflow.parentRunId"].isna()]
    jobs = runs[runs["tags.mlflow.parentRunId"].notna()]
    assert runs["experiment_id"].nunique() == 1 and len(parents) == 2 and len(jobs) == 4
    for _, parent in parents.iterrows():
        planner = parent["tags.sweep_dir"].rsplit("-", 1)[1]
        assert set(jobs[jobs["tags.mlflow.parentRunId"] == parent["run_id"]]["params.planner"]) == {planner}
    assert report.run(tiny("report", "report.experiment=shared", run="report", tracking=True))["jobs"] == 4
    dvc = (REPO / "dvc.yaml").read_text()
    assert dvc.count("tracking.sweep_experiment=crash-avoidance/main-job") == dvc.count("python -m stages.plan_eval -m")


@pytest.mark.slow  # end to end (about 45 s); the default suite keeps the promise by the unit test above
def test_sigterm_to_a_parallel_sweep_ends_every_run_killed(tmp_path):
    import signal

    sweep = tmp_path / "sweep"
    cmd = stage_cmd(tmp_path, "plan_eval", "planner=noop", "episodes=400", "speed=15,20", f"hydra.sweep.dir={sweep}", multirun=True)
    proc = subprocess.Popen(cmd, cwd=REPO, env=clean_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 240
    while len(list(sweep.glob("*/config.resolved.yaml"))) < 2:  # both parallel jobs have opened their runs
        assert proc.poll() is None and time.time() < deadline, proc.communicate()[0][-2000:]
        time.sleep(0.3)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)  # to the sweep's own process only: its workers are left to it
    out = proc.communicate(timeout=120)[0]
    assert proc.returncode == 143, out[-2000:]
    runs = runs_of(tmp_path)
    assert sorted(runs["status"]) == ["KILLED"] * 3, runs[["tags.mlflow.runName", "status"]]
