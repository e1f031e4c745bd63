"""Every tracked run says where it came from: the git commit (and whether the tree was dirty)
and the command that reproduces it."""

import subprocess

from pipeline.tracking import git_commit, git_state
from tests.test_reliability import REPO, clean_env, runs_of, stage_cmd


def test_runs_carry_the_commit_and_the_command(tmp_path):
    sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True).stdout.strip()
    cmd = stage_cmd(tmp_path, "plan_eval", "hydra/launcher=basic", "planner=noop", "episodes=1", "speed=15,20",
                    f"hydra.sweep.dir={tmp_path}/sweep", multirun=True)  # fmt: skip
    proc = subprocess.run(cmd, cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = runs_of(tmp_path)
    assert set(runs["tags.mlflow.source.git.commit"]) == {sha}
    assert set(runs["tags.git_dirty"]) <= {"true", "false"} and runs["tags.git_dirty"].notna().all()
    jobs = runs[runs["tags.mlflow.parentRunId"].notna()].sort_values("params.speed")
    assert [c.split(" speed=")[1].split()[0] for c in jobs["tags.command"]] == ["15", "20"]  # each job's own command
    assert all(c.startswith("python -m stages.plan_eval ") and "planner=noop" in c for c in jobs["tags.command"])
    parent = runs[runs["tags.mlflow.parentRunId"].isna()].iloc[0]
    assert parent["tags.command"].startswith("python -m stages.plan_eval -m ") and "speed=15,20" in parent["tags.command"]


def test_outside_a_checkout_the_commit_is_unknown(tmp_path):
    assert git_state(tmp_path) is None and git_commit(tmp_path) == "unknown"


def test_a_run_left_running_by_a_dead_process_is_closed_by_the_next_run(tmp_path, monkeypatch):
    """A store away when a run ended (or its process killed) leaves the run RUNNING; the next
    run this host opens in the store closes it FAILED, and leaves live processes' runs alone."""
    import sys

    from pipeline import tracking
    from pipeline.tracking import Tracker

    monkeypatch.setattr(tracking, "_orphans_closed", False)  # a fresh process

    uri, root = f"sqlite:///{tmp_path}/mlflow.db", str(tmp_path / "artifacts")
    dead = subprocess.run([sys.executable, "-c", f"from pipeline.tracking import Tracker; t = Tracker({uri!r}, 'exp', {root!r}); "
                           "print(t.start('never ended'))"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split()[-1]  # fmt: skip
    alive = Tracker(uri, "exp", root)
    alive.start("still running")  # this process: alive
    later = Tracker(uri, "other", root)
    later.start("next contact")
    client = later.client()
    assert client.get_run(dead).info.status == "FAILED"
    assert "had ended without closing it" in client.get_run(dead).data.tags["ended_by"]
    assert client.get_run(alive.run_id).info.status == "RUNNING"


def test_runs_left_running_are_looked_for_once_a_process_and_not_by_a_sweeps_jobs(tmp_path, monkeypatch):
    from pipeline import tracking
    from pipeline.tracking import PARENT_RUN_ENV, Tracker

    monkeypatch.setattr(tracking, "_orphans_closed", False)
    looked: list[str] = []
    monkeypatch.setattr(Tracker, "close_orphans", lambda self: looked.append(self.experiment) or [])
    uri, root = f"sqlite:///{tmp_path}/mlflow.db", str(tmp_path / "artifacts")
    parent = Tracker(uri, "sweep", root)
    parent.start("sweep parent")
    monkeypatch.setenv(PARENT_RUN_ENV, parent.run_id)
    monkeypatch.setenv("MLFLOW_EXPERIMENT_ID", parent.experiment_id())
    Tracker(uri, "sweep", root).start("a job")
    monkeypatch.delenv(PARENT_RUN_ENV)
    Tracker(uri, "other", root).start("a second run of the process")
    assert looked == ["sweep"]


def test_a_change_under_an_ignored_folder_leaves_the_commit_clean(tmp_path):
    """A results page names the commit its code ran at: rewriting the pages (or their figures)
    is not a change of that code; any other tracked change is."""
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "page.md").write_text("old\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "c")
    (tmp_path / "results" / "page.md").write_text("new\n")
    assert git_commit(tmp_path, ignore=("results",)).endswith(" (dirty)") is False
    assert git_commit(tmp_path).endswith(" (dirty)")
    (tmp_path / "code.py").write_text("x = 2\n")
    git_state.cache_clear()
    assert git_commit(tmp_path, ignore=("results",)).endswith(" (dirty)")
