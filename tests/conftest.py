import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
# one BLAS/OpenMP thread in this process and in every stage it starts, whatever subset runs:
# torch's threads only contend on these small problems
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def compose(config_name: str, overrides: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=overrides)


@pytest.fixture
def tiny(tmp_path, monkeypatch):
    """Compose a stage config shrunk to seconds, every path inside tmp_path, tracking off; the
    linear pair (trained in seconds; `predictor=fcn` etc. still override it) and one refit on the
    experience already there (`retrain.rounds=0`; a test of the rounds sets its own)."""
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)

    def make(config_name: str, *overrides: str, tracking: bool = False, run: str = "run"):
        base = [
            f"paths.data_dir={tmp_path}/data",
            f"paths.output_dir={tmp_path}/outputs",
            f"paths.run_dir={tmp_path}/{run}",
            f"tracking.enabled={str(tracking).lower()}",
            "predictor=linreg",
            "retrain.rounds=0",
        ]
        return compose(config_name, base + list(overrides))

    return make


def free_port() -> int:
    """A free TCP port on the loopback interface."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def train_tiny(root: Path) -> None:
    """A tiny warm-up buffer and linreg predictors trained on it, every path under `root`, tracking off."""
    from stages import train_predictors, warmup_collect

    base = [f"paths.data_dir={root}/data", f"paths.output_dir={root}/outputs", "tracking.enabled=false", "predictor=linreg"]
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("MLFLOW_TRACKING_URI", raising=False)
        warmup_collect.run(compose("warmup_collect", base + [f"paths.run_dir={root}/warm", "episodes=4"]))
        train_predictors.run(compose("train_predictors", base + [f"paths.run_dir={root}/train", "predictor.epochs=2"]))


@pytest.fixture(scope="session")
def trained_once(tmp_path_factory) -> Path:
    """`train_tiny` run once per session: the template every `trained` folder is copied from."""
    root = tmp_path_factory.mktemp("trained")
    train_tiny(root)
    return root


@pytest.fixture
def warmed(tmp_path, trained_once):
    """tmp_path holding the tiny warm-up buffer of `train_tiny` (data/ only, no models): a copy of
    the session's, the buffer `warmup_collect` would write there with `episodes=4`."""
    shutil.copytree(trained_once / "data", tmp_path / "data", dirs_exist_ok=True, symlinks=True)
    return tmp_path


@pytest.fixture
def trained(tiny, tmp_path, trained_once):
    """tmp_path holding a tiny warm-up buffer and linreg predictors trained on it: a private copy
    of the session's `trained_once` (the same seed and config give the same files), so a test
    may change or break its copy freely."""
    shutil.copytree(trained_once, tmp_path, dirs_exist_ok=True, symlinks=True)
    return tmp_path


@contextlib.contextmanager
def mlflow_server_at(folder: Path):
    """A real `mlflow server` on a free loopback port, its store and log inside `folder`; yields
    (url, stop(signal)). A failed start raises with the server's own output; the server and its
    workers are stopped whatever happens."""
    folder.mkdir(parents=True, exist_ok=True)
    port = free_port()
    log_path = folder / "server.log"
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "mlflow", "server", "--host", "127.0.0.1", "--port", str(port),
             "--backend-store-uri", f"sqlite:///{folder}/mlflow.db", "--artifacts-destination", str(folder / "artifacts"),
             "--workers", "1"],  # fmt: skip
            stdout=log,
            stderr=subprocess.STDOUT,
            # no GenAI job runner (it forks 8 worker processes that fight the server's start for the
            # cores, and nothing here submits a job)
            env={**{k: v for k, v in os.environ.items() if not k.startswith("MLFLOW_")}, "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"},
            start_new_session=True,  # its own process group: the server's workers are stopped with it
        )
    url = f"http://127.0.0.1:{port}"

    def stop(sig=signal.SIGTERM) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()

    try:
        deadline = time.time() + 90
        while True:
            try:
                urllib.request.urlopen(f"{url}/health", timeout=2).close()
                break
            except OSError:
                if proc.poll() is not None or time.time() > deadline:
                    raise RuntimeError(f"mlflow server did not start (exit {proc.poll()}):\n{log_path.read_text()[-3000:]}")
                time.sleep(0.5)
        yield url, stop
    finally:
        stop()


def make_predictor(kind: str, agent: str, window: int, **net):
    """A fresh `Predictor` with the network of conf/predictor/<kind>.yaml; `net` overrides
    the network's own keys (`hidden=8`), ignored for a network without them (linreg)."""
    from omegaconf import OmegaConf

    from pipeline.predictors.predictor import Predictor

    node = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "predictor" / f"{kind}.yaml"))["net"]
    node.update({k: v for k, v in net.items() if k in node})
    return Predictor(kind, agent, window, node)
