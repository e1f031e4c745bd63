"""What is guaranteed, checked by injecting the failures: no lost, partial or mixed output; bad
input refused before work, naming the key or file; tracking faults bounded; run state true."""

import contextlib
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

import pipeline.io
from pipeline.data.buffer import SCHEMA, SCHEMA_VERSION, BufferFileError, read_buffer, write_buffer
from pipeline.io import HOST, OutputError, clean_stale, publish
from pipeline.predictors import ArtifactError, load_pair, save_pair
from pipeline.predictors.artifact import manifest_window
from pipeline.tracking import TrackingError
from pipeline.value.model import FORMAT as VALUE_FORMAT, load_value
from stages import plan_eval, retrain, train_predictors, train_value, warmup_collect
from tests.conftest import free_port, make_predictor, mlflow_server_at

REPO = Path(__file__).resolve().parents[1]


class InjectedFault(OSError):
    pass


def fail_commit(monkeypatch, n: int) -> list:
    """Make the n-th publish (1-based) of this process raise; returns the list of targets published."""
    real = pipeline.io._commit
    calls = []

    def commit(tmp, target, *, exclusive):
        calls.append(target)
        if len(calls) == n:
            raise InjectedFault(f"injected failure at publish #{n} ({target})")
        return real(tmp, target, exclusive=exclusive)

    monkeypatch.setattr(pipeline.io, "_commit", commit)
    return calls


def visible_files(root: Path) -> dict[Path, str]:
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file() and ".tmp" not in p.name}


def temporaries(root: Path) -> list[Path]:
    return [p for p in root.rglob("*") if p.name.endswith(".tmp")]


def assert_complete(root: Path) -> None:
    """Every visible buffer reads and every model folder loads as one pair (a value folder as one value)."""
    for path in root.rglob("*.parquet"):
        read_buffer(path)
    for manifest in root.rglob("manifest.json"):
        if json.loads(manifest.read_text()).get("format") == VALUE_FORMAT:
            load_value(manifest.parent)
        else:
            load_pair(manifest.parent, window=5)


STAGE_RUNS = {
    "warmup_collect": (warmup_collect, ["episodes=2", "seed=3"]),
    "train_predictors": (train_predictors, ["predictor.epochs=1", "seed=3"]),
    "plan_eval": (plan_eval, ["episodes=1", "n=5", "h=2"]),
    "retrain": (retrain, ["retrain.epochs=1", "retrain.eval_episodes=1"]),
    "train_value": (train_value, ["value.epochs=1", "value.members=1", "value.hidden=8"]),
}


@pytest.mark.parametrize("stage", STAGE_RUNS)
def test_a_failure_at_each_publish_leaves_previous_outputs_intact(stage, tiny, trained, monkeypatch):
    tmp_path = trained
    module, overrides = STAGE_RUNS[stage]
    plan_eval.run(tiny("plan_eval", "episodes=1", "n=5", "h=2", run="seed-experience"))  # retrain needs experience
    calls = fail_commit(monkeypatch, 0)  # count the publishes of a normal run
    module.run(tiny(stage, *overrides, run="first"))
    publishes = len(calls)
    assert publishes >= 2  # at least the resolved config and metrics.json
    for n in range(1, publishes + 1):
        before = visible_files(tmp_path)
        fail_commit(monkeypatch, n)
        with pytest.raises(InjectedFault):
            module.run(tiny(stage, *overrides, run=f"fail{n}"))
        after = visible_files(tmp_path)
        changed = [p for p in before if after.get(p) != before[p]]
        # a publish that succeeded before the fault replaced a whole output with a whole new one
        assert all(p.parent.name in ("linreg", "value") or p.suffix == ".parquet" for p in changed), changed
        assert not temporaries(tmp_path), temporaries(tmp_path)
        assert not (tmp_path / f"fail{n}" / "metrics.json").exists()
        assert_complete(tmp_path)
    fail_commit(monkeypatch, 0)
    module.run(tiny(stage, *overrides, run="after"))  # the next run succeeds
    assert (tmp_path / "after" / "metrics.json").is_file()
    assert_complete(tmp_path)


def test_a_killed_writer_leaves_no_visible_placeholder_and_its_temporaries_are_cleaned(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale_file = tmp_path / f".plan_eval.parquet.{HOST}-{dead.pid}.abcd1234.tmp"
    stale_file.write_bytes(b"half")
    stale_dir = tmp_path / f".linreg.{HOST}-{dead.pid}.abcd1234.tmp"
    stale_dir.mkdir()
    live = tmp_path / f".other.{HOST}-{os.getpid()}.abcd1234.tmp"  # a live writer's temporary is left alone
    live.write_bytes(b"in progress")
    elsewhere = tmp_path / f".shared.otherhost-{dead.pid}.abcd1234.tmp"  # another host's (shared disk): not ours to judge
    elsewhere.write_bytes(b"another node writing")
    with publish(tmp_path / "plan_eval.parquet", exclusive=True) as out:
        out.tmp.write_bytes(b"whole")
    assert not stale_file.exists() and not stale_dir.exists() and live.exists() and elsewhere.exists()
    assert out.path.read_bytes() == b"whole"
    # exclusive names never overwrite and never show an empty placeholder
    with publish(tmp_path / "plan_eval.parquet", exclusive=True) as out2:
        assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == ["plan_eval.parquet"]
        out2.tmp.write_bytes(b"second")
    assert out2.path.name == "plan_eval-2.parquet"
    assert clean_stale(tmp_path) == []
    old = time.time() - 2 * 24 * 3600
    os.utime(elsewhere, (old, old))
    assert clean_stale(tmp_path) == [elsewhere]  # abandoned for days: removed whoever wrote it


def test_a_model_folder_is_swapped_whole(tmp_path):
    torch.manual_seed(0)
    old = {agent: make_predictor("linreg", agent, 5) for agent in ("cav", "hdv")}
    folder = save_pair(old, tmp_path / "linreg")
    old_bytes = visible_files(folder)
    new = {agent: make_predictor("linreg", agent, 5) for agent in ("cav", "hdv")}
    for pred in new.values():
        torch.nn.init.constant_(next(pred.parameters()), 0.5)
    with pytest.MonkeyPatch.context() as mp:
        fail_commit(mp, 1)
        with pytest.raises(InjectedFault):
            save_pair(new, folder)
    assert visible_files(folder) == old_bytes  # the old pair, whole
    save_pair(new, folder)
    assert visible_files(folder) != old_bytes
    load_pair(folder, window=5)
    assert not temporaries(tmp_path)


def test_a_mixed_pair_is_refused_naming_both_files(tmp_path):
    one = save_pair({a: make_predictor("linreg", a, 5) for a in ("cav", "hdv")}, tmp_path / "one")
    two = save_pair({a: make_predictor("linreg", a, 5) for a in ("cav", "hdv")}, tmp_path / "two")
    (one / "hdv.pt").write_bytes((two / "hdv.pt").read_bytes())
    with pytest.raises(ArtifactError, match=r"cav\.pt and .*hdv\.pt are not one published pair"):
        load_pair(one, window=5)
    (one / "manifest.json").unlink()
    with pytest.raises(ArtifactError, match=r"manifest\.json: missing"):
        load_pair(one, window=5)


def test_non_finite_weights_are_never_published(tmp_path):
    preds = {a: make_predictor("linreg", a, 5) for a in ("cav", "hdv")}
    with torch.no_grad():
        next(preds["hdv"].parameters())[0] = float("nan")
    with pytest.raises(ArtifactError, match="hdv predictor: non-finite"):
        save_pair(preds, tmp_path / "linreg")
    assert not (tmp_path / "linreg").exists() and not temporaries(tmp_path)


def test_non_finite_values_in_a_buffer_are_refused_naming_file_column_and_count(trained):
    path = trained / "data" / "warmup.parquet"
    df = read_buffer(path)
    df.loc[df.index[:3], "vx"] = np.nan
    df.loc[df.index[5], "y"] = np.inf
    with pytest.raises(BufferFileError, match=r"cannot write, non-finite.*y: 1 of .*vx: 3 of"):
        write_buffer(df, trained / "bad.parquet")
    assert not (trained / "bad.parquet").exists()
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, schema=SCHEMA, preserve_index=False)
    pq.write_table(table.replace_schema_metadata({b"pipeline.schema_version": SCHEMA_VERSION.encode()}), trained / "bad.parquet")
    with pytest.raises(BufferFileError, match=r"bad\.parquet: refused, non-finite.*y: 1 of .*vx: 3 of"):
        read_buffer(trained / "bad.parquet")


def test_buffer_path_problems_are_named_before_any_work(tiny, tmp_path):
    (tmp_path / "data" / "warmup.parquet").mkdir(parents=True)
    with pytest.raises(BufferFileError, match=r"warmup\.parquet: is a folder"):
        train_predictors.run(tiny("train_predictors"))
    (tmp_path / "data" / "warmup.parquet").rmdir()
    (tmp_path / "data" / "warmup.parquet").write_bytes(b"")
    with pytest.raises(BufferFileError, match=r"warmup\.parquet: is an empty \(0-byte\) file"):
        train_predictors.run(tiny("train_predictors"))
    empty = pd.DataFrame({f.name: pd.Series(dtype=f.type.to_pandas_dtype()) for f in SCHEMA})
    write_buffer(empty, tmp_path / "data" / "warmup.parquet")
    with pytest.raises(BufferFileError, match=r"warmup\.parquet: holds no transitions"):
        train_predictors.run(tiny("train_predictors"))
    assert not (tmp_path / "run").exists() and not (tmp_path / "outputs" / "models").exists()


def test_an_unwritable_output_folder_is_found_before_any_episode(tiny, tmp_path, monkeypatch):
    (tmp_path / "blocker").write_text("a file where a folder should be")
    simulated = []
    monkeypatch.setattr(warmup_collect, "run_episodes", lambda *a, **k: simulated.append(1))
    with pytest.raises(OutputError, match=r"paths\.warmup_buffer: cannot write in .*blocker"):
        warmup_collect.run(tiny("warmup_collect", f"paths.data_dir={tmp_path}/blocker/data"))
    assert simulated == []


def test_metrics_are_strict_json_and_non_finite_ones_are_refused(tiny, tmp_path):
    from pipeline.stage import stage_run

    with stage_run(tiny("warmup_collect")) as sr:
        with pytest.raises(ValueError, match=r"non-finite .*\['bad'\]"):
            sr.finish({"good": 1.0, "bad": float("nan")})
        sr.finish({"good": 1.0, "none": None})
    assert json.loads((tmp_path / "run" / "metrics.json").read_text()) == {"good": 1.0, "none": None}


def test_files_respect_the_umask(tiny, tmp_path):
    old = os.umask(0o022)
    try:
        warmup_collect.run(tiny("warmup_collect", "episodes=1"))
    finally:
        os.umask(old)
    assert (tmp_path / "run" / "metrics.json").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "data" / "warmup.parquet").stat().st_mode & 0o777 == 0o644


def test_run_folders_are_unique_within_one_second():
    from omegaconf import OmegaConf

    import pipeline.config  # noqa: F401 - registers the resolver

    a, b = (OmegaConf.create({"x": "${run_tag:}", "y": "${run_tag:}"}) for _ in range(2))
    assert a.x == a.y  # one value per run (jobs of a sweep share it) ...
    assert a.x != b.x  # ... and a new one for the next run
    assert "${run_tag:}" in (REPO / "conf" / "config.yaml").read_text()


# ---- tracking faults -------------------------------------------------------------------------


def test_an_unreachable_tracking_server_fails_fast_before_any_work(tiny, tmp_path, monkeypatch):
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"http://127.0.0.1:{free_port()}")
    start = time.monotonic()
    with pytest.raises(TrackingError, match=r"MLFLOW_TRACKING_URI.*tracking\.enabled=false"):
        warmup_collect.run(tiny("warmup_collect", "episodes=1", tracking=True))
    assert time.monotonic() - start < 10
    assert not (tmp_path / "data").exists() and not (tmp_path / "run").exists()


def test_a_tracking_server_lost_mid_run_costs_bounded_time_and_no_local_output(tiny, trained, monkeypatch, caplog):
    tmp_path = trained
    with mlflow_server_at(tmp_path / "server") as (url, stop_server):
        monkeypatch.setenv("MLFLOW_TRACKING_URI", url)
        real_evaluate = plan_eval.evaluate
        killed_at = []

        def evaluate_after_the_server_dies(*args, **kwargs):
            stop_server(signal.SIGKILL)
            killed_at.append(time.monotonic())
            return real_evaluate(*args, **kwargs)

        monkeypatch.setattr(plan_eval, "evaluate", evaluate_after_the_server_dies)
        m = plan_eval.run(tiny("plan_eval", "episodes=1", "n=5", "h=2", tracking=True))
        after_kill_s = time.monotonic() - killed_at[0]
    assert after_kill_s < 30 + 10  # <= 30 s of retries plus the episode itself
    assert (tmp_path / "run" / "metrics.json").is_file() and Path(m["experience"]).is_file()
    assert f"not logged to {url}" in caplog.text and "metrics.json" in caplog.text


def test_two_stages_on_a_brand_new_database_both_succeed(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("MLFLOW_")}
    env["MLFLOW_TRACKING_URI"] = f"sqlite:///{tmp_path}/fresh.db"
    procs = [
        subprocess.Popen([sys.executable, "-m", "stages.warmup_collect", "episodes=1", f"paths.data_dir={tmp_path}/d{i}",
                          f"paths.output_dir={tmp_path}/o{i}", f"hydra.run.dir={tmp_path}/r{i}"],  # fmt: skip
                         cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for i in range(2)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1][-2000:] for o in outs]
    import mlflow

    mlflow.set_tracking_uri(env["MLFLOW_TRACKING_URI"])
    runs = mlflow.search_runs(experiment_names=["crash-avoidance"])
    mlflow.set_tracking_uri("")
    assert list(runs["status"]) == ["FINISHED", "FINISHED"]


# ---- run state: sweeps, signals, one-line errors ---------------------------------------------


def stage_cmd(tmp_path: Path, stage: str, *overrides: str, multirun: bool = False) -> list[str]:
    return [sys.executable, "-m", f"stages.{stage}", *(["-m"] if multirun else []), f"paths.data_dir={tmp_path}/data",
            f"paths.output_dir={tmp_path}/outputs", *overrides]  # fmt: skip


def clean_env() -> dict:
    return {k: v for k, v in os.environ.items() if not k.startswith(("MLFLOW_", "CRASH_AVOIDANCE_"))}


def runs_of(tmp_path: Path) -> pd.DataFrame:
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    runs = mlflow.search_runs(search_all_experiments=True)
    mlflow.set_tracking_uri("")
    return runs


def test_basic_launcher_sweep_with_a_failed_job_marks_its_parent_failed(tmp_path):
    # a valid grid (the sweep checks every cell first) whose second job fails at run time: the
    # default planner has no model pair in tmp_path
    cmd = stage_cmd(tmp_path, "plan_eval", "hydra/launcher=basic", "planner=noop,escape", "episodes=1", "speed=15",
                    f"hydra.sweep.dir={tmp_path}/sweep", multirun=True)  # fmt: skip
    proc = subprocess.run(cmd, cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1
    assert "already active" not in proc.stderr
    runs = runs_of(tmp_path)
    parent = runs[runs["tags.mlflow.parentRunId"].isna()].iloc[0]
    children = runs[runs["tags.mlflow.parentRunId"].notna()]
    assert list(children["status"]) == ["FINISHED"]  # the noop job ran in the sweep's process
    assert parent["status"] == "FAILED"
    assert (parent["tags.jobs_finished"], parent["tags.jobs_failed"], parent["tags.jobs_expected"]) == ("1", "1", "2")


def test_basic_launcher_sweep_tracks_every_job(tmp_path):
    cmd = stage_cmd(tmp_path, "plan_eval", "hydra/launcher=basic", "planner=noop", "episodes=1", "speed=15,20",
                    f"hydra.sweep.dir={tmp_path}/sweep", multirun=True)  # fmt: skip
    proc = subprocess.run(cmd, cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = runs_of(tmp_path)
    assert sorted(runs["status"]) == ["FINISHED"] * 3
    parent = runs[runs["tags.mlflow.parentRunId"].isna()].iloc[0]
    assert parent["tags.jobs_finished"] == "2" and parent["tags.jobs_failed"] == "0"


def interruptible() -> None:
    """In the child before it starts: Ctrl-C's default action. A test run launched in the
    background without job control (`cmd &` in a script, some CI runners) inherits SIGINT as
    ignored, and a Python started so never raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("sig, code, word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_a_signal_closes_the_run_as_killed_with_one_line(tmp_path, sig, code, word):
    run_dir = tmp_path / "run"
    cmd = stage_cmd(tmp_path, "warmup_collect", "episodes=500", f"hydra.run.dir={run_dir}")
    proc = subprocess.Popen(cmd, cwd=REPO, env=clean_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=interruptible)  # fmt: skip
    deadline = time.time() + 120
    while not (run_dir / "config.resolved.yaml").exists():  # the run is open and episodes are being simulated
        assert proc.poll() is None and time.time() < deadline, proc.communicate()[1][-2000:]
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err[-2000:]
    noise = ("it/s]", "%|", " INFO mlflow")  # progress bars; MLflow's note that it made the database
    lines = [ln for ln in err.splitlines() if ln.strip() and not any(n in ln for n in noise)]
    assert len(lines) == 1 and word in lines[0], err[-2000:]
    assert runs_of(tmp_path).iloc[0]["status"] == "KILLED"
    assert not (tmp_path / "data" / "warmup.parquet").exists() and not temporaries(tmp_path)


def test_sigterm_to_a_run_shared_across_processes_stops_its_workers_and_writes_no_experience(tmp_path):
    """plan_eval with jobs=2: the signal closes the run KILLED, the worker processes go with it,
    and no experience buffer (nor metrics) appears."""
    import psutil

    run_dir = tmp_path / "run"
    cmd = stage_cmd(tmp_path, "plan_eval", "planner=brake", "episodes=5000", "jobs=2", f"hydra.run.dir={run_dir}")
    proc = subprocess.Popen(cmd, cwd=REPO, env=clean_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=interruptible)  # fmt: skip
    parent = psutil.Process(proc.pid)
    deadline = time.time() + 120
    while len([c for c in parent.children(recursive=True) if "loky" in " ".join(c.cmdline())]) < 2:  # both workers up
        assert proc.poll() is None and time.time() < deadline, proc.communicate()[1][-2000:]
        time.sleep(0.2)
    workers = parent.children(recursive=True)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err[-2000:]
    _, alive = psutil.wait_procs(workers, timeout=30)
    assert not alive, [p.cmdline() for p in alive]
    assert runs_of(tmp_path).iloc[0]["status"] == "KILLED"
    assert not list((tmp_path / "data").rglob("*.parquet")) and not (run_dir / "metrics.json").exists()


def test_a_validation_error_is_one_line_naming_the_key(tmp_path):
    proc = subprocess.run(stage_cmd(tmp_path, "warmup_collect", "+spead=20"), cwd=REPO, env=clean_env(),
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == ["error: spead: unknown key (not in the AppConfig schema); did you mean `speed`?"]
    full = subprocess.run(stage_cmd(tmp_path, "warmup_collect", "+spead=20"), cwd=REPO, env={**clean_env(), "HYDRA_FULL_ERROR": "1"},
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert full.returncode == 1 and "Traceback" in full.stderr


def test_a_pair_of_another_kind_or_window_is_refused_before_the_run_opens(tiny, trained, monkeypatch):
    simulated = []
    monkeypatch.setattr(plan_eval, "evaluate", lambda *a, **k: simulated.append(1))
    with pytest.raises(ArtifactError, match=r"manifest\.json: the pair's window is 5 but window=3"):
        plan_eval.run(tiny("plan_eval", "window=3", "predictor.artifact=${paths.models_dir}/linreg", run="w3", tracking=True))
    with pytest.raises(ArtifactError, match=r"the pair's kind is 'linreg' but predictor\.kind='fcn'"):
        plan_eval.run(tiny("plan_eval", "predictor=fcn", "predictor.artifact=${paths.models_dir}/linreg", run="fcn", tracking=True))
    assert simulated == [] and not (trained / "outputs" / "mlflow.db").exists()  # no run was opened


@pytest.mark.parametrize("window", ["5", True, 0, None])
def test_a_manifest_window_that_is_not_a_positive_integer_is_refused_by_file(trained, window):
    pair = trained / "outputs/models/linreg"
    assert manifest_window(pair) == 5
    manifest = pair / "manifest.json"
    record = {k: v for k, v in json.loads(manifest.read_text()).items() if k != "window"}
    manifest.write_text(json.dumps(record if window is None else {**record, "window": window}))
    with pytest.raises(ArtifactError, match=r"manifest\.json: the pair's window is .*, not a positive integer"):
        manifest_window(pair)


def test_training_needs_two_episodes_and_says_so_before_work(tiny, tmp_path):
    warmup_collect.run(tiny("warmup_collect", "episodes=1", run="w"))
    with pytest.raises(BufferFileError, match=r"warmup\.parquet: holds 1 episode\(s\) with CAV rows; training needs at least 2"):
        train_predictors.run(tiny("train_predictors", run="t"))
    assert not (tmp_path / "t").exists()


@pytest.mark.parametrize("damage", ["no-cav-rows", "a-column-dropped"])
def test_a_buffer_without_cav_rows_or_a_column_is_refused_before_the_run_opens(tiny, trained, damage):
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    path = trained / "data" / "warmup.parquet"
    table = pq.read_table(path)
    table = table.filter(pc.not_equal(table["role"], "cav")) if damage == "no-cav-rows" else table.drop_columns(["brake"])
    pq.write_table(table, path)
    message = r"holds 0 episode\(s\) with CAV rows" if damage == "no-cav-rows" else r"missing column\(s\) \['brake'\]"
    with pytest.raises(BufferFileError, match=rf"warmup\.parquet: {message}"):
        train_predictors.run(tiny("train_predictors", run="t"))
    assert not (trained / "t").exists()


def test_an_output_folder_that_is_a_file_is_named_as_such(tiny, trained):
    (trained / "data" / "experience").write_text("not a folder")
    with pytest.raises(OutputError, match=r"^paths\.experience_dir: .*experience is a file, expected a folder"):
        plan_eval.run(tiny("plan_eval", "episodes=1"))


def test_an_interrupted_first_use_of_a_store_leaves_no_half_made_database(tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    from pipeline.tracking import Tracker

    db = tmp_path / "mlflow.db"
    real = MlflowClient.search_experiments

    def interrupted(self, *args, **kwargs):  # Ctrl-C while MLflow creates the tables
        real(self, *args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(MlflowClient, "search_experiments", interrupted)
    with pytest.raises(KeyboardInterrupt):
        Tracker(f"sqlite:///{db}", "exp", str(tmp_path / "artifacts")).client()
    assert not db.exists() and not temporaries(tmp_path)
    monkeypatch.setattr(MlflowClient, "search_experiments", real)
    tracker = Tracker(f"sqlite:///{db}", "exp", str(tmp_path / "artifacts"))
    tracker.start("after")  # the next use makes the store whole
    tracker.end()
    assert db.exists()


def test_a_store_path_that_is_a_folder_is_refused_at_once(tmp_path):
    """MLflow itself would retry opening a folder as a database for about two minutes."""
    from pipeline.tracking import Tracker

    (tmp_path / "mlflow.db").mkdir()
    with pytest.raises(TrackingError, match=r"mlflow\.db is a folder, not a sqlite database file"):
        Tracker(f"sqlite:///{tmp_path / 'mlflow.db'}", "exp", str(tmp_path / "artifacts")).client()


def test_a_half_made_store_is_named_with_the_fix(tmp_path):
    import sqlite3

    from pipeline.tracking import Tracker

    db = tmp_path / "mlflow.db"
    with contextlib.closing(sqlite3.connect(db)) as con:  # what a kill in the middle of MLflow's schema leaves
        con.execute("create table span_metrics(x)")
        con.commit()
    with pytest.raises(TrackingError) as error:
        Tracker(f"sqlite:///{db}", "exp", str(tmp_path / "artifacts")).client()
    message = str(error.value)
    assert "\n" not in message and f"{db} is not a complete MLflow database" in message and f"rm {db}" in message


def test_an_unknown_key_gets_the_projects_hint_before_hydras(tmp_path):
    proc = subprocess.run(stage_cmd(tmp_path, "warmup_collect", "warmup.episodes=3"), cwd=REPO, env=clean_env(),
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == ["error: warmup.episodes: unknown key (not in the WarmupConfig schema); did you mean `episodes`?"]


def test_a_broken_yaml_file_is_named_with_its_line(tmp_path):
    extra = tmp_path / "conf" / "planner"
    extra.mkdir(parents=True)
    (extra / "broken.yaml").write_text("name: broken\n_target_: x\n  bad: [1, 2\n")
    proc = subprocess.run(stage_cmd(tmp_path, "plan_eval", "--config-dir", str(tmp_path / "conf"), "planner=broken"), cwd=REPO,
                          env=clean_env(), capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [f"error: {extra / 'broken.yaml'}, line 3, column 6: not valid YAML (mapping values are not allowed here)"]


def test_a_full_disk_names_the_file_and_keeps_the_previous_one(tiny, trained, monkeypatch):
    import errno

    import pyarrow.parquet as pq

    buffer = trained / "data" / "warmup.parquet"
    before = buffer.read_bytes()

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pq, "write_table", full)
    with pytest.raises(OutputError, match=rf"^{buffer}: not written, no space left on device; the previous warmup.parquet"):
        warmup_collect.run(tiny("warmup_collect", "episodes=2"))
    assert buffer.read_bytes() == before and not temporaries(trained)


def test_relative_paths_are_taken_from_the_repo_root_wherever_the_command_runs(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    relative = os.path.relpath(tmp_path / "data", REPO)  # e.g. ../../tmp/.../data
    cmd = [sys.executable, "-m", "stages.warmup_collect", "episodes=1", f"paths.data_dir={relative}", f"paths.output_dir={tmp_path}/outputs",
           "tracking.enabled=false", f"hydra.run.dir={tmp_path}/run"]  # fmt: skip
    proc = subprocess.run(cmd, cwd=elsewhere, env=clean_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "data" / "warmup.parquet").is_file() and not any(elsewhere.iterdir())
