"""What every stage does around its work.

`stage_run` (a context manager): validate the config, check the stage's inputs (exist, right
type, not empty) and output folders (writable) and the tracking store, all before any work;
then open the tracked run. `StageRun.finish` refuses non-finite metrics and writes
`metrics.json` (strict JSON, atomically) in the run directory and logs the same to MLflow.

`main_of` builds a stage's command-line entry point around its pure `run(cfg)`: a known error
(bad config key, missing or corrupt file, unreachable tracking) prints one line naming the key
or file and exits 1 (`HYDRA_FULL_ERROR=1` shows the traceback); Ctrl-C exits 130 and SIGTERM
143, each with one line, after the run was marked KILLED and temporaries removed.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import re
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from pipeline.components import flatten
from pipeline.config import REPO_ROOT, AppConfig, unknown_override, validate
from pipeline.errors import NonFiniteError, Refused, Terminated, UserError
from pipeline.io import check_writable_dir, claim, write_text_atomic
from pipeline.tracking import SWEPT_KEYS_ENV, Tracker

log = logging.getLogger(__name__)

LOGGED_PARAMS = ("stage", "speed", "n", "h", "episodes", "seed", "window")
CONF_DIR = REPO_ROOT / "conf"
NAMED_KEYS = ("speed", "n", "h", "planner", "predictor")  # already in every plan_eval run name


def write_json_atomic(path: Path, payload: dict) -> Path:
    """Strict JSON (no NaN/Infinity), written atomically."""
    return write_text_atomic(path, json.dumps(payload, indent=2, sort_keys=True, allow_nan=False))


TIMING_CONTEXT = ("episode_processes", "busy_cores", "cpus")
"""What wall-clock measurements depend on, kept beside them: the processes a run shared its
episodes among, how many cores were busy meanwhile (`CoreMeter`) and how many there are."""


def is_timing(key: str) -> bool:
    """Wall-clock measurements (decision_ms_p50, ...) and their context (`TIMING_CONTEXT`): real
    results, but not reproducible."""
    return "_ms_" in key or key.endswith("_ms") or key in TIMING_CONTEXT


def non_finite_metrics(metrics: dict) -> list[str]:
    return [k for k, v in metrics.items() if isinstance(v, float) and not math.isfinite(v)]


@dataclass
class StageRun:
    cfg: AppConfig
    run_dir: Path
    tracker: Tracker
    model: dict | None = None  # the predictors this run uses (see `stage_run`)
    targets: dict[str, Path] | None = None  # config key -> where this run publishes it (see `stage_run`)
    name: str = ""  # the run's name, as in MLflow and the stage's log lines (see `run_name`)

    def finish(self, metrics: dict) -> dict:
        """Write the numbers to metrics.json (flat, finite, strict JSON: what DVC and MLflow read
        as metrics), wall-clock timings to timing.json (they differ run to run: kept out of the
        file DVC hashes, so the same inputs give the same dvc.lock) and the strings (paths, ids)
        to run_info.json (with the run's name as `run_name`); log all to MLflow. Returns all."""
        bad = [k for k, v in metrics.items() if isinstance(v, (dict, list))]
        if bad:
            raise TypeError(f"metrics must be flat, got nested values for {bad}")
        bad = non_finite_metrics(metrics)
        if bad:
            raise NonFiniteError(f"{self.cfg.stage}: non-finite (NaN or inf) metrics {bad}; nothing was published as metrics.json")
        if self.name:
            metrics = {**metrics, "run_name": self.name}
        info = {k: v for k, v in metrics.items() if isinstance(v, str)}
        timing = {k: v for k, v in metrics.items() if k not in info and is_timing(k)}
        numbers = {k: v for k, v in metrics.items() if k not in info and k not in timing}
        paths = [write_json_atomic(self.run_dir / "run_info.json", info)]  # always: no stale one in a reused folder
        paths.append(write_json_atomic(self.run_dir / "timing.json", timing))
        paths.append(write_json_atomic(self.run_dir / "metrics.json", numbers))
        log.info("%s: metrics -> %s", self.cfg.stage, paths[-1])
        self.tracker.log_metrics({**numbers, **timing})
        for path in paths:
            self.tracker.log_artifact(path)
        return metrics


def params_of(cfg: AppConfig, extra: dict | None = None) -> dict:
    params = {k: getattr(cfg, k) for k in LOGGED_PARAMS}
    params["family"] = cfg.scenario.family
    params["predictor"] = cfg.predictor.kind
    params.update(flatten({k: v for k, v in vars(cfg.predictor).items() if k != "artifact"}, "predictor"))
    params.update(flatten(cfg.planner, "planner"))
    params.update(extra or {})
    return params


def run_name(app: AppConfig, model: str | None = None) -> str:
    """The stage and what distinguishes this run, e.g. `plan_eval speed=25 n=30 h=3 mpc/linreg`:
    plus, inside a sweep, the values of the other swept keys (`scenario=cut_in`). `model`: the
    predictor folder's name when it is not the kind's default (`linreg-retrained`)."""
    parts = [app.stage]
    if app.stage == "plan_eval":
        parts += [f"speed={app.speed:g}", f"n={app.n}", f"h={app.h}", f"{app.planner['name']}/{model or app.predictor.kind}"]
    elif app.stage in ("train_predictors", "retrain"):
        parts.append(model or app.predictor.kind)
    elif app.stage == "warmup_collect":
        parts.append(f"episodes={app.episodes}")
    elif app.stage == "train_value":
        parts.append(Path(app.value.artifact).name)
    swept = [k for k in os.environ.get(SWEPT_KEYS_ENV, "").split(",") if k and k not in NAMED_KEYS]
    if swept and _sweep_dir():
        from hydra.core.hydra_config import HydraConfig

        for override in HydraConfig.get().overrides.task:
            key = override.split("=", 1)[0].lstrip("+~")
            if key in swept:
                parts.append(override.lstrip("+~"))
    return " ".join(parts)


def _swept_overrides() -> list[str]:
    """This multirun job's values of the keys its sweep varies (`seed=1`); [] outside a sweep."""
    swept = [k for k in os.environ.get(SWEPT_KEYS_ENV, "").split(",") if k]
    if not (swept and _sweep_dir()):
        return []
    from hydra.core.hydra_config import HydraConfig

    return [o.lstrip("+~") for o in HydraConfig.get().overrides.task if o.split("=", 1)[0].lstrip("+~") in swept]


def job_output(path: Path | str, key: str) -> Path:
    """Where this run publishes the output `key` names: `path` itself, except in a multirun job
    that did not set `key`, where the job's swept values are added to the name
    (`models/fcn` -> `models/fcn-seed1`, `warmup.parquet` -> `warmup-seed1.parquet`), so parallel
    jobs never publish over each other."""
    path = Path(path)
    swept = _swept_overrides()
    if not swept or _set_on_command_line(key):
        return path
    label = "-".join(re.sub(r"[^A-Za-z0-9._]+", "", k.rsplit(".", 1)[-1] + v) for k, v in (o.split("=", 1) for o in swept))
    return path.with_name(f"{path.stem}-{label}{path.suffix}" if path.suffix == ".parquet" else f"{path.name}-{label}")


def command_of(stage: str, *called: str) -> str:
    """The command that reproduces this run: the stage and its command-line overrides; when the
    stage was called without Hydra's command line (`run(cfg)`), the overrides in `called`."""
    from hydra.core.hydra_config import HydraConfig

    overrides = list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else list(called)
    return " ".join(["python", "-m", f"stages.{stage}", *overrides])


def _set_on_command_line(key: str) -> bool:
    from hydra.core.hydra_config import HydraConfig

    return any(o.split("=", 1)[0].lstrip("+~") == key for o in HydraConfig.get().overrides.task)


def episode_processes(jobs: int) -> int:
    """The processes a run shares its episodes among: `jobs`; for 0, every core, except in a
    job of a multirun whose launcher runs jobs side by side (it already keeps the cores busy): 1."""
    if jobs:
        return jobs
    if _sweep_dir():
        from hydra.core.hydra_config import HydraConfig

        if not str(HydraConfig.get().launcher.get("_target_", "")).endswith("BasicLauncher"):
            return 1
    return os.cpu_count() or 1


class CoreMeter:
    """How many cores were busy, on average, while the `with` block ran: the machine's busy
    CPU time (every process's) over the wall-clock time, from /proc/stat at entry and exit, times
    the core count. Near 1 on 2 cores, the timed work had a core to itself; near 2, it shared them
    (two episode processes, two sweep jobs side by side, anything else running), which inflates
    decision times. `busy_cores` is None where /proc/stat cannot be read (not Linux)."""

    def __enter__(self) -> "CoreMeter":
        self.busy_cores = None
        self._start = _cpu_times()
        return self

    def __exit__(self, *exc) -> None:
        end = _cpu_times()
        if self._start is None or end is None:
            return
        busy, total = (e - s for s, e in zip(self._start, end))
        self.busy_cores = (os.cpu_count() or 1) * busy / total if total > 0 else 0.0


def _cpu_times() -> tuple[int, int] | None:
    """(busy, total) jiffies of all cores since boot, from /proc/stat's `cpu` line (idle and
    iowait are not busy), or None where it cannot be read."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:9]]
    except (OSError, ValueError, IndexError):
        return None
    idle = fields[3] + fields[4]
    return sum(fields) - idle, sum(fields)


def _sweep_dir() -> str | None:
    """The sweep directory when running as a Hydra multirun job, else None."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized():
        return None
    hc = HydraConfig.get()
    return str(hc.sweep.dir) if hc.mode == RunMode.MULTIRUN else None


def check_outputs(folders: Iterable[tuple[str, str | Path]]) -> None:
    """Each (config key, folder) must be writable; raises naming the key and the folder."""
    for key, folder in folders:
        check_writable_dir(folder, key)


@contextlib.contextmanager
def stage_run(
    cfg: DictConfig,
    extra_params: dict | None = None,
    *,
    inputs: Callable[[AppConfig], None] | None = None,
    outputs: Callable[[AppConfig], Iterable[tuple[str, str | Path]]] | None = None,
    model: Callable[[AppConfig], dict] | None = None,
    publishes: Iterable[str] = (),
) -> Iterator[StageRun]:
    """Validate `cfg`, check inputs (`inputs(app)` raises if one is unusable), the predictors
    (`model(app)` checks and describes them: {"folder", "pair_id", "source"}, logged as
    `model.*` params and named in the run name) and output folders (`outputs(app)` lists
    (key, folder)), claim what the run publishes (`publishes`: config keys of paths, at
    `job_output` of their value: a second live run publishing there is refused), then open the
    tracked run of this stage."""
    app = validate(cfg)
    if inputs is not None:
        inputs(app)
    used = model(app) if model else None  # the predictors: found, of this kind and window, before anything is made
    tracker = Tracker.from_config(app.tracking)
    if tracker.enabled:
        tracker.client()  # an unusable tracking store fails here, in seconds, before any folder is made
    run_dir = Path(app.paths.run_dir)
    check_outputs([("paths.run_dir", run_dir), *(outputs(app) if outputs else [])])
    name = run_name(app, Path(used["folder"]).name if used and not used.get("source") else None)
    targets = {key: job_output(OmegaConf.select(cfg, key), key) for key in publishes}
    with contextlib.ExitStack() as owned:
        for key, path in targets.items():
            owned.enter_context(contextlib.closing(claim(path, key)))
        with tracker.run(name=name, tags={"stage": app.stage, "command": command_of(app.stage)}, sweep_dir=_sweep_dir()):
            tracker.log_params(params_of(app, {**(extra_params or {}), **{f"model.{k}": v for k, v in (used or {}).items()}}))
            log.info("%s: inputs checked; run folder %s; MLflow run %s", name, run_dir, tracker.run_id or "(tracking off)")
            resolved = write_text_atomic(run_dir / "config.resolved.yaml", OmegaConf.to_yaml(cfg))
            tracker.log_artifact(resolved)
            yield StageRun(app, run_dir, tracker, used, targets, name)


def broken_yaml(argv: list[str]) -> str | None:
    """The first config file that is not valid YAML, under conf/ or a `--config-dir` /
    `-cd` of `argv`, as `<file>, line L, column C: <problem>`; None if all parse. Hydra would
    report it as a long traceback."""
    import yaml

    dirs = [CONF_DIR]
    for i, arg in enumerate(argv):
        if arg in ("--config-dir", "-cd") and i + 1 < len(argv):
            dirs.append(Path(argv[i + 1]))
        elif arg.startswith("--config-dir="):
            dirs.append(Path(arg.split("=", 1)[1]))
    for folder in dirs:
        for path in sorted(Path(folder).rglob("*.yaml")) if Path(folder).is_dir() else []:
            try:
                yaml.safe_load(path.read_text())
            except yaml.YAMLError as e:
                mark = getattr(e, "problem_mark", None)
                where = f", line {mark.line + 1}, column {mark.column + 1}" if mark else ""
                return f"{path}{where}: not valid YAML ({getattr(e, 'problem', None) or e})"
            except (OSError, UnicodeDecodeError) as e:
                return f"{path}: cannot be read ({e})"
    return None


def _raise_terminated(signum, frame) -> None:
    raise Terminated()


def _in_multirun() -> bool:
    return _sweep_dir() is not None


def main_of(
    config_name: str, run: Callable[[DictConfig], dict], summary: Callable[[dict], str], objective: str | None = None
) -> Callable[[], None]:
    """The `python -m stages.<name>` entry point of a stage: Hydra around `run`, with the
    error, Ctrl-C and SIGTERM behaviour of the module docstring. `summary(metrics)` is logged.
    The task returns `metrics[objective]` (a float) for sweepers that optimise it (optuna)."""
    import hydra

    @hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name=config_name)
    def task(cfg: DictConfig) -> float | None:
        try:
            metrics = run(cfg)
        except UserError as e:
            if _in_multirun() or os.environ.get("HYDRA_FULL_ERROR") == "1":
                raise
            print(f"error: {e}", file=sys.stderr)
            sys.exit(1)
        log.info("%s: %s", metrics.get("run_name") or run_name(validate(cfg)), summary(metrics))  # the name the run was opened under
        return float(metrics[objective]) if objective else None

    def main() -> None:
        from pipeline.sweep import close_open_sweeps

        signal.signal(signal.SIGTERM, _raise_terminated)
        broken = broken_yaml(sys.argv[1:]) or unknown_override(sys.argv[1:])
        if broken:
            print(f"error: {broken}", file=sys.stderr)
            sys.exit(1)
        try:
            task()
        except Refused as r:
            if os.environ.get("HYDRA_FULL_ERROR") == "1":
                raise r.error from None
            print(f"error: {r.error}", file=sys.stderr)
            sys.exit(1)
        except KeyboardInterrupt:
            close_open_sweeps(interrupted=True)
            print(f"{config_name}: interrupted (Ctrl-C); its run is marked KILLED, finished outputs are kept", file=sys.stderr)
            sys.exit(130)
        except Terminated:
            close_open_sweeps(interrupted=True)
            print(f"{config_name}: terminated (SIGTERM); its run is marked KILLED, finished outputs are kept", file=sys.stderr)
            sys.exit(143)

    return main
