"""Sweeps through the distributed launchers: a real local Ray head, and submitit's local twin.

Both are scaling-out checks, about a minute each with the cluster's start and stop: `slow`
(`python -m pytest -m slow tests/test_launchers.py`). The default suite keeps the launchers a
single machine uses: joblib (`tests/stages/test_pipeline.py`) and basic (`tests/test_reliability.py`)."""

import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from tests.conftest import free_port

REPO = Path(__file__).resolve().parents[1]

# Ray turns 127.0.0.1 into the machine's interface address unless told it is a single-host
# cluster; this keeps every connection of the test cluster on the loopback interface.
LOOPBACK_RAY = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "token"}


def clean_env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MLFLOW_", "RAY_", "CRASH_AVOIDANCE_"))}
    env.update(LOOPBACK_RAY)
    env.update(extra)
    return env


def sweep(tmp_path: Path, launcher_overrides: list[str], env: dict) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "stages.plan_eval", "-m", "predictor=linreg", *launcher_overrides, "speed=15,20", "n=5,10",
           "episodes=1", "h=2", f"paths.data_dir={tmp_path}/data", f"paths.output_dir={tmp_path}/outputs",
           f"hydra.sweep.dir={tmp_path}/sweep"]  # fmt: skip
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=900)


def child_runs(tmp_path: Path):
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    exp = next(e for e in mlflow.search_experiments() if "-sweep/" in e.name)
    runs = mlflow.search_runs(experiment_ids=[exp.experiment_id])
    mlflow.set_tracking_uri("")
    parents = runs[runs["tags.mlflow.parentRunId"].isna()]
    return parents, runs[runs["tags.mlflow.parentRunId"].notna()]


def _ray(args: list[str], env: dict, timeout_s: float) -> subprocess.CompletedProcess:
    proc = subprocess.run(["ray", *args], env=env, capture_output=True, text=True, timeout=timeout_s)
    if proc.returncode != 0:
        raise RuntimeError(f"`ray {' '.join(args)}` exited {proc.returncode}:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}")
    return proc


@pytest.fixture
def ray_head():
    """A loopback Ray head that owns everything it needs: its HOME (so the auth token that
    RAY_AUTH_MODE=token requires is made here, not taken from the machine), temp dir and port.
    Stopped and removed whatever happens; a failed start shows Ray's own output."""
    pytest.importorskip("hydra_plugins.hydra_ray_launcher")
    temp = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))  # short: Ray's unix socket paths have a length limit
    home = temp / "home"
    home.mkdir()
    env = clean_env(HOME=str(home))
    port = free_port()
    start = ["start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2",
             "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp / 'ray'}"]  # fmt: skip
    try:
        _ray(["get-auth-token", "--generate"], env, 60)
        assert (home / ".ray" / "auth_token").is_file()
        _ray(start, env, 180)
        yield f"127.0.0.1:{port}", env
    finally:
        subprocess.run(["ray", "stop", "--force"], env=env, capture_output=True, timeout=120)
        shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.slow
def test_sweep_on_a_ray_cluster_by_its_address(trained, ray_head):
    tmp_path = trained
    address, env = ray_head
    proc = sweep(tmp_path, ["hydra/launcher=ray", f"hydra.launcher.ray.init.address={address}"], env)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "Ray Launcher is launching 4 jobs" in proc.stdout + proc.stderr
    parents, children = child_runs(tmp_path)
    # the cluster's workers did not inherit the driver's environment: they found the parent by the sweep dir
    assert len(parents) == 1 and len(children) == 4
    assert set(children["tags.mlflow.parentRunId"]) == {parents.iloc[0]["run_id"]}
    assert children["metrics.success_rate"].notna().all()


@pytest.mark.slow
def test_sweep_through_submitit_local(trained):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    tmp_path = trained
    proc = sweep(tmp_path, ["hydra/launcher=submitit_local"], clean_env())
    assert proc.returncode == 0, proc.stderr[-4000:]
    parents, children = child_runs(tmp_path)
    assert len(parents) == 1 and len(children) == 4
    assert children["metrics.success_rate"].notna().all()


@pytest.mark.parametrize("address, mode", [(None, "token"), ("10.0.0.5:6379", None)])
def test_a_ray_instance_the_sweep_starts_requires_a_token(tmp_path, monkeypatch, address, mode):
    """No address: the sweep starts its own single-machine Ray (every service on 127.0.0.1) that
    requires Ray's token. A cluster address: the cluster's own settings apply."""
    from hydra import compose, initialize_config_dir

    from hydra.utils import instantiate

    from pipeline.config import register_configs

    register_configs()
    monkeypatch.delenv("RAY_AUTH_MODE", raising=False)
    monkeypatch.delenv("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", raising=False)
    extra = [f"hydra.launcher.ray.init.address={address}"] if address else []
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("plan_eval", ["hydra/launcher=ray", f"paths.run_dir={tmp_path}", *extra], return_hydra_config=True)
    (ray_callback,) = [c for c in cfg.hydra.callbacks.values() if c._target_ == "pipeline.sweep.LocalRayCallback"]  # configured
    instantiate(ray_callback).on_multirun_start(config=cfg)  # as Hydra runs it when the sweep starts
    assert os.environ.get("RAY_AUTH_MODE") == mode
    assert os.environ.get("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER") == ("0" if mode else None)


@pytest.mark.slow
def test_a_token_ray_refuses_a_client_without_the_token(tmp_path):
    pytest.importorskip("ray")
    script = (
        "import os, subprocess, sys, ray\n"
        "ray.init(include_dashboard=False)\n"
        "addr = ray.get_runtime_context().gcs_address\n"
        "env = {k: v for k, v in os.environ.items() if not k.startswith('RAY_')}\n"
        f"env['HOME'] = {str(tmp_path / 'outsider')!r}\n"
        "p = subprocess.run([sys.executable, '-c', f'import ray; ray.init(address={addr!r})'], env=env, capture_output=True, text=True, timeout=120)\n"
        "print('outsider', p.returncode, 'AuthenticationError' in p.stderr)\n"
        "ray.shutdown()\n"
    )
    (tmp_path / "outsider").mkdir()
    env = {**clean_env(), "HOME": str(tmp_path / "owner"), "RAY_AUTH_MODE": "token"}
    (tmp_path / "owner").mkdir()
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
    assert "outsider 1 True" in proc.stdout, proc.stdout[-2000:] + proc.stderr[-2000:]


@pytest.mark.slow
def test_the_sweeps_own_ray_listens_on_loopback_only(trained):
    """While a ray-launcher sweep without an address runs, no Ray process listens on an
    interface other than the loopback."""
    import psutil

    pytest.importorskip("hydra_plugins.hydra_ray_launcher")
    tmp_path = trained
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MLFLOW_", "RAY_", "CRASH_AVOIDANCE_"))}  # none of LOOPBACK_RAY
    env["HOME"] = str(tmp_path / "home")
    (tmp_path / "home").mkdir()
    cmd = [sys.executable, "-m", "stages.plan_eval", "-m", "hydra/launcher=ray", "planner=noop", "episodes=200", "speed=15,20",
           "tracking.enabled=false", f"paths.data_dir={tmp_path}/data", f"paths.output_dir={tmp_path}/outputs", f"hydra.sweep.dir={tmp_path}/sweep"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.time() + 240
        while len(list((tmp_path / "sweep").glob("*/config.resolved.yaml"))) < 2:  # the jobs run on Ray's workers
            assert proc.poll() is None and time.time() < deadline, proc.communicate()[0][-3000:]
            time.sleep(0.5)
        exposed = []
        for conn in psutil.net_connections(kind="inet"):
            if conn.status != psutil.CONN_LISTEN or not conn.pid:
                continue
            with contextlib.suppress(psutil.Error):
                name = " ".join(psutil.Process(conn.pid).cmdline())[:80]
                if "ray" in name and not conn.laddr.ip.startswith(("127.", "::ffff:127.", "::1")):
                    exposed.append(f"{conn.laddr.ip}:{conn.laddr.port} {name}")
        assert not exposed, exposed
    finally:
        out = proc.communicate(timeout=300)[0]
    assert proc.returncode == 0, out[-3000:]
