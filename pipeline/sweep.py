"""MLflow bookkeeping for Hydra multiruns: one experiment and one parent run per sweep.

`MlflowSweepCallback.on_multirun_start` runs in the parent process before any job: it proves
the tracking store answers, creates the tracking database, the sweep's experiment (named after
the sweep directory, so every job of one sweep lands in one experiment) and a parent run, and
hands their ids to the jobs through the environment (MLFLOW_EXPERIMENT_ID,
CRASH_AVOIDANCE_PARENT_RUN_ID). Parallel workers then only ever open child runs in an existing
database: a brand-new database hit by several workers at once fails with an alembic error.

The parent run's final status tells the truth: FINISHED only when every job of the grid has a
FINISHED child run; FAILED otherwise (with `jobs_failed` / `jobs_finished` / `jobs_expected`
tags); KILLED on Ctrl-C or SIGTERM. A job whose process died without closing its run (a killed
worker) is still RUNNING when the sweep ends: it is closed then, FAILED (KILLED after Ctrl-C),
with an `ended_by` tag. Hydra skips `on_multirun_end` when a job raised, so the same closing
runs from an exit handler.

Before any job: a grid with no jobs is refused, and the sweep claims its folder
(`hydra.sweep.dir`), so a second live sweep into the same folder is refused by name.
"""

from __future__ import annotations

import atexit
import logging
import math
import os
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from pipeline.errors import ConfigError, Refused, UserError
from pipeline.io import claim
from pipeline.tracking import PARENT_RUN_ENV, SWEEP_TAG, SWEPT_KEYS_ENV, Tracker, sweep_experiment_name

log = logging.getLogger(__name__)
_OPEN: list["MlflowSweepCallback"] = []


def close_open_sweeps(interrupted: bool) -> None:
    """Close this process's open parent runs (the stage entry point calls it on Ctrl-C/SIGTERM)."""
    for callback in list(_OPEN):
        callback._close(interrupted)


def grid_of(overrides: list[str]) -> tuple[dict[str, str], int | None]:
    """({swept key: its values as written}, number of jobs of the grid or None when a key is
    not a plain list, e.g. an interval for the optuna sweeper)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except Exception:  # noqa: BLE001 - not ours to validate here; Hydra reports it
        return {}, None
    swept, counts = {}, []
    for o in parsed:
        if o.is_sweep_override():
            swept[o.key_or_group] = o.input_line.split("=", 1)[1]
            try:
                counts.append(len(list(o.sweep_string_iterator())) if o.is_discrete_sweep() else None)
            except Exception:  # noqa: BLE001 - e.g. a glob, expanded by the sweeper only
                counts.append(None)
    return swept, (None if None in counts else math.prod(counts))


def close_child_runs(tracker: Tracker, exp_id: str, parent_id: str, interrupted: bool) -> dict[str, int]:
    """End the sweep's child runs still RUNNING (their process is gone: the sweep is over) and
    count the children by final status."""
    runs = tracker.search_all_runs([exp_id], filter_string=f"tags.mlflow.parentRunId = '{parent_id}'")
    counts: dict[str, int] = {}
    for run in runs:
        status = run.info.status
        if status in ("RUNNING", "SCHEDULED"):
            status = "KILLED" if interrupted else "FAILED"
            tracker.end_run(run.info.run_id, status, "sweep: its job ended without closing the run")
        counts[status] = counts.get(status, 0) + 1
    return counts


def protect_local_ray(config: DictConfig) -> None:
    """A Ray instance the sweep starts itself (the ray launcher with no address) is a
    single-machine one: every Ray service listens on 127.0.0.1 (Ray's single-machine mode), and
    it requires Ray's token (made by Ray in ~/.ray/auth_token, readable by its owner only). With
    an address, the cluster's own settings apply."""
    launcher = config.hydra.get("launcher") or {}
    if str(launcher.get("_target_", "")).endswith("RayLauncher") and not (launcher.get("ray") or {}).get("init", {}).get("address"):
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        os.environ.setdefault("RAY_AUTH_MODE", "token")


class LocalRayCallback(Callback):
    """A sweep's launcher settings for its own Ray instance (`protect_local_ray`), set before
    the launcher starts it."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        protect_local_ray(config)


def check_not_empty(overrides: list[str], expected: int | None) -> None:
    if expected == 0:
        empty = [o for o in overrides if grid_of([o])[1] == 0]
        raise ConfigError(f"{', '.join(empty) or 'the sweep'}: the grid has no jobs; give each swept key at least one value")


def check_cells(config: DictConfig, grid: list[str]) -> int:
    """Before the first job of a grid (Hydra's basic sweeper): every value of every swept key, with
    the other keys at their first value, is composed as its job will be (the launcher's own
    `load_sweep_config`, job number and output folder) and validated, so a sweep whose later cell
    is invalid fails before any job runs, naming the cell. A grid the check cannot expand (another
    sweeper, a `glob`) is left to the launch. Returns the number of configs checked."""
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import ConfigCompositionException, MissingConfigException
    from omegaconf import open_dict

    from pipeline.config import validate

    if "BasicSweeper" not in str(OmegaConf.select(config, "hydra.sweeper._target_", default="")):
        return 0
    try:
        parsed = OverridesParser.create().parse_overrides(grid)
        swept = [(o, list(o.sweep_string_iterator())) for o in parsed if o.is_sweep_override()]
    except Exception:  # noqa: BLE001 - what the check cannot expand, the launch reports
        return 0
    if not swept or any(not o.is_discrete_sweep() or not values for o, values in swept):
        return 0
    fixed = [o.input_line for o in parsed if not o.is_sweep_override()]
    firsts = [f"{o.get_key_element()}={values[0]}" for o, values in swept]
    loader, hydra_cfg = GlobalHydra.instance().config_loader(), HydraConfig.instance()
    before, checked = hydra_cfg.cfg, 0
    try:
        for i, (o, values) in enumerate(swept):
            for value in values[1:] if i else values:
                cell = f"{o.get_key_element()}={value}"
                try:
                    cfg = loader.load_sweep_config(config, [*fixed, *firsts[:i], cell, *firsts[i + 1 :]])
                except (MissingConfigException, ConfigCompositionException) as e:
                    raise ConfigError(f"sweep cell {cell}: {str(e).splitlines()[0]}") from None
                with open_dict(cfg):  # what the launcher sets before the job runs
                    cfg.hydra.job.id = cfg.hydra.job.num = checked
                    cfg.hydra.runtime.output_dir = str(Path(str(cfg.hydra.sweep.dir)) / str(cfg.hydra.sweep.subdir))
                hydra_cfg.set_config(cfg)
                with open_dict(cfg):
                    del cfg["hydra"]
                try:
                    validate(cfg)
                except ConfigError as e:
                    raise ConfigError(f"sweep cell {cell}: {e}") from None
                checked += 1
    except ConfigError:
        raise
    except Exception as e:  # noqa: BLE001 - the check's own trouble never stops a sweep: its jobs report
        log.warning("sweep: the cells were not checked before the launch (%s: %s)", type(e).__name__, e)
    finally:
        hydra_cfg.cfg = before
    return checked


class MlflowSweepCallback(Callback):
    def __init__(self) -> None:
        self._tracker: Tracker | None = None
        self._exp_id: str | None = None
        self._expected: int | None = None
        self._closed = True
        self._owner = None  # the sweep folder's claim, held until the sweep ends

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            self._start(config)
        except UserError as e:
            self._release()
            raise Refused(e) from e

    def _start(self, config: DictConfig) -> None:
        overrides = list(OmegaConf.to_container(config.hydra.overrides.task, resolve=False))  # as typed: `seed=${hydra:job.num}` too
        grid = overrides + [f"{k}={v}" for k, v in self._search_space(config, overrides).items()]
        swept, self._expected = grid_of(grid)
        check_not_empty(grid, self._expected)
        check_cells(config, grid)
        sweep_dir = str(config.hydra.sweep.dir)
        self._owner = claim(sweep_dir, "hydra.sweep.dir")
        atexit.register(self._release)
        os.environ[SWEPT_KEYS_ENV] = ",".join(swept)  # the jobs' run names and output names
        tracking = config.tracking
        if not tracking.enabled:
            return
        name = sweep_experiment_name(tracking.experiment, config.stage, sweep_dir, tracking.get("sweep_experiment"))
        tracker = Tracker(tracking.uri, name, tracking.artifact_root)
        self._exp_id = tracker.experiment_id()
        tracker.start(
            f"sweep {Path(sweep_dir).name}",
            tags={"stage": f"{config.stage}-sweep", SWEEP_TAG: sweep_dir, "overrides": " ".join(overrides),
                  "command": " ".join(["python", "-m", f"stages.{config.stage}", "-m", *overrides])},  # fmt: skip
        )
        space = self._search_space(config, overrides)
        self._tracker, self._closed = tracker, False
        fixed = {o.split("=", 1)[0].lstrip("+~"): o.split("=", 1)[1] for o in overrides if "=" in o}
        tracker.log_params({**fixed, **space})  # the grid (or search space) and the fixed overrides
        if self._expected is not None:
            tracker.set_tags({"jobs_expected": self._expected})
        os.environ["MLFLOW_EXPERIMENT_ID"] = self._exp_id
        os.environ[PARENT_RUN_ENV] = tracker.run_id
        _OPEN.append(self)
        atexit.register(self._close, interrupted=False)  # Hydra skips on_multirun_end after a failed job

    @staticmethod
    def _search_space(config: DictConfig, overrides: list[str]) -> dict[str, str]:
        """The sweeper's own params (an experiment's grid, optuna's search space) unless the
        command line sets the key."""
        cli_keys = {o.split("=", 1)[0].lstrip("+~") for o in overrides if "=" in o}
        return {str(k): str(v) for k, v in (config.hydra.sweeper.get("params") or {}).items() if str(k) not in cli_keys}

    def _release(self) -> None:
        if self._owner is not None:
            self._owner.close()
            self._owner = None

    def _close(self, interrupted: bool) -> None:
        self._release()
        if self._closed or self._tracker is None:
            return
        self._closed = True
        if self in _OPEN:
            _OPEN.remove(self)
        tracker = self._tracker
        try:
            counts = close_child_runs(tracker, self._exp_id, tracker.run_id, interrupted)
        except Exception as e:  # noqa: BLE001 - the store may be gone; close what we can
            log.warning("sweep: cannot read the jobs' runs (%s)", e)
            counts = {}
        finished = counts.get("FINISHED", 0)
        failed = sum(counts.values()) - finished
        missing = max(0, self._expected - sum(counts.values())) if self._expected is not None else 0
        tracker.set_tags({"jobs_finished": finished, "jobs_failed": failed + missing})
        if interrupted:
            status = "KILLED"
        elif failed or missing or (self._expected is None and not finished):
            status = "FAILED"
        else:
            status = "FINISHED"
        tracker.end(status)
        if status != "FINISHED":
            log.warning("sweep %s: %s (%d jobs finished, %d failed or never ran)", tracker.run_id, status, finished, failed + missing)
        for key in ("MLFLOW_EXPERIMENT_ID", PARENT_RUN_ENV, SWEPT_KEYS_ENV):
            os.environ.pop(key, None)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        self._close(interrupted=False)
        self._release()
