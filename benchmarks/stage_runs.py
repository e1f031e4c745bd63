"""Running a pipeline stage as a subprocess for a benchmark: its metrics and wall time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def run_stage(name: str, workdir: Path, run: str, *overrides: str, one_thread: bool = False) -> tuple[dict, float]:
    """`python -m stages.<name>` with every path under `workdir`, tracking off; returns the
    run's metrics.json and the seconds it took. `one_thread`: OMP/MKL on one core (no thread
    oversubscription on a shared machine)."""
    cmd = [
        sys.executable, "-m", f"stages.{name}",
        f"paths.data_dir={workdir}/data", f"paths.output_dir={workdir}/outputs",
        f"hydra.run.dir={workdir}/runs/{run}", "tracking.enabled=false", *overrides,
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"} if one_thread else None
    start = time.perf_counter()
    subprocess.run(cmd, cwd=REPO, env=env, check=True, stdout=subprocess.DEVNULL)
    elapsed = time.perf_counter() - start
    return json.loads((workdir / "runs" / run / "metrics.json").read_text()), elapsed
