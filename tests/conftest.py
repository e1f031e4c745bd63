import os
import socket
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def compose(config_name: str, overrides: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=overrides)


@pytest.fixture
def tiny(tmp_path, monkeypatch):
    """Compose a stage config shrunk to seconds, every path inside tmp_path, tracking off."""
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)

    def make(config_name: str, *overrides: str, tracking: bool = False, run: str = "run"):
        base = [
            f"paths.data_dir={tmp_path}/data",
            f"paths.output_dir={tmp_path}/outputs",
            f"paths.run_dir={tmp_path}/{run}",
            f"tracking.enabled={str(tracking).lower()}",
        ]
        return compose(config_name, base + list(overrides))

    return make


def free_port() -> int:
    """A free TCP port on the loopback interface."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def trained(tiny, tmp_path):
    """tmp_path holding a tiny warm-up buffer and linreg predictors trained on it."""
    from stages import train_predictors, warmup_collect

    warmup_collect.run(tiny("warmup_collect", "episodes=4", run="warm"))
    train_predictors.run(tiny("train_predictors", "predictor.epochs=2", run="train"))
    return tmp_path
