"""Experiment tracking behind one small service object (MLflow's client inside).

Stages open a run with `Tracker.run(...)` (a context manager) and log through it. The tracker
uses an explicit `MlflowClient` and run id, never MLflow's process-global "active run", so a
sweep's parent run and its jobs' runs can live in one process (the basic launcher).

Faults are bounded, and never cost local outputs:
- before any work, `start` proves the tracking store answers (an unreachable server fails in a
  few seconds, naming MLFLOW_TRACKING_URI and `tracking.enabled=false`);
- HTTP retries are capped (MLFLOW_HTTP_REQUEST_* defaults below, ~30 s at worst per call);
- once a call fails mid-run the tracker stops calling the server, keeps a list of what it could
  not log, and reports it when the run ends (`not_logged`); the stage's files are all on disk.
- a brand-new sqlite database is created under a file lock: concurrent first use is safe.

The run ends FINISHED, FAILED (an exception) or KILLED (Ctrl-C, SIGTERM).

A run left RUNNING because its process died or the store was away when it ended is closed
FAILED (with an `ended_by` tag) by the next run this host opens in the same store: each run
records its `host` and `pid`, and a RUNNING run whose process is gone has ended.

Every run carries its provenance as tags: the git commit (`mlflow.source.git.commit`, with
`git_dirty` saying whether tracked files had uncommitted changes) and the command that made it
(`command`, set by the stage).

Inside a sweep, the parent process creates the experiment and a parent run first and hands
their ids to the jobs through MLFLOW_EXPERIMENT_ID / CRASH_AVOIDANCE_PARENT_RUN_ID (see
`pipeline.sweep`); a job then opens a child run. Jobs on machines that do not inherit the
parent's environment (an existing Ray or Slurm cluster) find both from their sweep directory:
the experiment is named after it and the parent run carries it as a tag.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import subprocess
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator, Mapping
from pathlib import Path

from pipeline.errors import Terminated, UserError
from pipeline.io import HOST, pid_alive

log = logging.getLogger(__name__)

PARENT_RUN_ENV = "CRASH_AVOIDANCE_PARENT_RUN_ID"
SWEEP_TAG = "sweep_dir"
SWEPT_KEYS_ENV = "CRASH_AVOIDANCE_SWEPT_KEYS"  # the keys a sweep varies, for its jobs' run names
HTTP_LIMITS = {  # MLflow's own defaults retry a lost server for minutes; these cap one call near 30 s
    "MLFLOW_HTTP_REQUEST_MAX_RETRIES": "2",
    "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR": "1",
    "MLFLOW_HTTP_REQUEST_BACKOFF_JITTER": "0",
    "MLFLOW_HTTP_REQUEST_TIMEOUT": "8",
}
QUIET = {  # a stage's output is its own lines (it logs its run id itself)
    "MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR": "false",
    "MLFLOW_SUPPRESS_PRINTING_URL_TO_STDOUT": "true",
    "MLFLOW_PRINT_MODEL_URLS_ON_CREATION": "false",
}
PROBE_TIMEOUT_S = 3.0  # one attempt: an unreachable or hung server fails in seconds, before any work
REFUSED_CODES = {"INVALID_PARAMETER_VALUE", "RESOURCE_ALREADY_EXISTS", "RESOURCE_DOES_NOT_EXIST", "BAD_REQUEST",
                 "INVALID_STATE", "PERMISSION_DENIED"}  # fmt: skip  # the store answered and refused one call


REPO_ROOT = Path(__file__).resolve().parents[1]


@functools.cache
def git_state(repo: Path = REPO_ROOT, ignore: tuple[str, ...] = ()) -> tuple[str, bool] | None:
    """(commit, whether tracked files have uncommitted changes) of `repo`, changes under the
    folders `ignore` aside; None outside a checkout."""
    spec = ["--", ".", *(f":(exclude){folder}" for folder in ignore)] if ignore else []
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", *spec], cwd=repo, capture_output=True,
                               text=True, check=True).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    return sha, bool(dirty.strip())


def git_commit(repo: Path = REPO_ROOT, ignore: tuple[str, ...] = ()) -> str:
    """The commit `repo` is at, with ` (dirty)` when tracked files (those under `ignore` aside)
    have uncommitted changes; `unknown` outside a git checkout."""
    state = git_state(repo, ignore)
    return "unknown" if state is None else f"{state[0]}{' (dirty)' if state[1] else ''}"


def source_tags() -> dict[str, str]:
    state = git_state()
    if state is None:
        return {"mlflow.source.git.commit": "unknown"}
    return {"mlflow.source.git.commit": state[0], "git_dirty": str(state[1]).lower()}


class TrackingError(UserError, RuntimeError):
    """The tracking store cannot be used; says how to fix it or run without it."""


def sweep_experiment_name(base: str, stage: str, sweep_dir: str, fixed: str | None = None) -> str:
    """The experiment of a sweep's runs: `fixed` (tracking.sweep_experiment) when set, so several
    sweeps share one (the main job's rows), else one per sweep, named after its folder."""
    return fixed or f"{base}/{stage}-sweep/{Path(sweep_dir).name}"


def _flatten(d: Mapping, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, f"{key}."))
        else:
            out[key] = v
    return out


def _is_http(uri: str) -> bool:
    return uri.startswith(("http://", "https://"))


def probe(uri: str) -> None:
    """Prove that the tracking server at `uri` answers HTTP at all (any status counts)."""
    url = f"{uri.rstrip('/')}/api/2.0/mlflow/experiments/get-by-name?experiment_name=__probe__"
    try:
        urllib.request.urlopen(url, timeout=PROBE_TIMEOUT_S).close()
        return
    except urllib.error.HTTPError:
        return  # it answered (a 404 for the probe's name is fine)
    except (urllib.error.URLError, OSError) as e:
        error = getattr(e, "reason", e)
    raise TrackingError(
        f"tracking server {uri} does not answer ({error}); it comes from MLFLOW_TRACKING_URI (or tracking.uri). "
        "Start the server, unset MLFLOW_TRACKING_URI for the local sqlite store, or run with tracking.enabled=false"
    )


@contextlib.contextmanager
def _sqlite_lock(uri: str) -> Iterator[None]:
    """Serialise a process's first use of a sqlite store: MLflow creates its schema on first
    use, and two processes doing it at once fail (duplicate column / alembic errors)."""
    if not uri.startswith("sqlite:///"):
        yield
        return
    import fcntl

    db = Path(uri.removeprefix("sqlite:///"))
    db.parent.mkdir(parents=True, exist_ok=True)
    with open(db.with_name(db.name + ".lock"), "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


HALF_MADE = ("already exists", "duplicate column", "no such table", "no such column", "Online migration", "alembic")


def _create_sqlite_store(uri: str) -> None:
    """A new sqlite store is made whole or not at all: MLflow builds its schema in a temporary
    beside the file, which then takes the file's name in one rename. A first use interrupted
    (Ctrl-C, a kill) leaves no database, only a temporary that the next publish removes."""
    if not uri.startswith("sqlite:///"):
        return
    db = Path(uri.removeprefix("sqlite:///"))
    if db.is_dir():  # MLflow would retry opening it for minutes before failing
        raise TrackingError(f"tracking.uri={uri}: {db} is a folder, not a sqlite database file")
    if db.exists():
        return
    from mlflow.tracking import MlflowClient

    from pipeline.io import clean_stale, temp_name

    clean_stale(db.parent)  # the temporaries of first uses that were killed
    tmp = temp_name(db)
    try:
        MlflowClient(tracking_uri=f"sqlite:///{tmp}").search_experiments(max_results=1)
        os.replace(tmp, db)
    finally:
        tmp.unlink(missing_ok=True)


def _unusable(uri: str, e: Exception) -> str:
    text = f"{type(e).__name__}: {' '.join(str(e).split())[:200]}"  # one line, whatever the store printed
    if uri.startswith("sqlite:///") and any(mark in str(e) for mark in HALF_MADE):
        db = uri.removeprefix("sqlite:///")
        return (f"tracking store {db} is not a complete MLflow database ({text}); a first use that was interrupted while "
                f"creating it leaves it so. If it holds no runs you need, delete it (rm {db}) and run again; "
                "or point tracking.uri elsewhere, or run with tracking.enabled=false")  # fmt: skip
    return f"tracking store {uri} cannot be used ({text}); fix MLFLOW_TRACKING_URI (or tracking.uri), or run with tracking.enabled=false"


_orphans_closed = False  # this process has closed the runs dead processes left RUNNING


class Tracker:
    """Logs one stage run. With `enabled=False` every call is a no-op."""

    def __init__(self, uri: str, experiment: str, artifact_root: str, enabled: bool = True, sweep_experiment: str | None = None):
        self.uri, self.experiment, self.artifact_root, self.enabled = uri, experiment, artifact_root, enabled
        self.sweep_experiment = sweep_experiment
        self._client = None
        self.run_id: str | None = None
        self.lost: str | None = None  # why the store stopped answering mid-run
        self.not_logged: list[str] = []

    @classmethod
    def from_config(cls, tracking) -> "Tracker":
        return cls(tracking.uri, tracking.experiment, tracking.artifact_root, tracking.enabled, tracking.sweep_experiment)

    def client(self):
        """The `MlflowClient` of this store (mlflow imported on first use: it costs ~1 s).
        The first call proves the store works and creates a sqlite schema under a lock."""
        if self._client is None:
            for key, value in {**HTTP_LIMITS, **QUIET}.items():
                os.environ.setdefault(key, value)
            if _is_http(self.uri):
                probe(self.uri)
            from mlflow.tracking import MlflowClient

            logging.getLogger("mlflow.store.db.utils").setLevel(logging.WARNING)  # "Creating initial MLflow database tables..."
            try:
                with _sqlite_lock(self.uri):
                    _create_sqlite_store(self.uri)
                    client = MlflowClient(tracking_uri=self.uri)
                    client.search_experiments(max_results=1)
            except TrackingError:
                raise
            except Exception as e:  # noqa: BLE001 - the store's own error types vary by backend
                raise TrackingError(_unusable(self.uri, e)) from None
            self._client = client
        return self._client

    def experiment_id(self, name: str | None = None) -> str:
        name = name or self.experiment
        client = self.client()
        exp = client.get_experiment_by_name(name)
        if exp is not None:
            return exp.experiment_id
        if _is_http(self.uri):
            artifact_location = None  # the server stores (proxies) artifacts: workers need no shared disk
        elif "://" in self.artifact_root:
            artifact_location = self.artifact_root
        else:
            artifact_location = Path(self.artifact_root).resolve().as_uri()
        try:
            return client.create_experiment(name, artifact_location=artifact_location)
        except Exception:  # noqa: BLE001 - created meanwhile by another process
            exp = client.get_experiment_by_name(name)
            if exp is None:
                raise
            return exp.experiment_id

    def _sweep_parent(self, sweep_dir: str, stage: str) -> tuple[str, str] | None:
        """(experiment id, parent run id) of the sweep that owns `sweep_dir`, if tracked."""
        client = self.client()
        exp = client.get_experiment_by_name(sweep_experiment_name(self.experiment, stage, sweep_dir, self.sweep_experiment))
        if exp is None:
            return None
        runs = client.search_runs([exp.experiment_id], filter_string=f"tags.{SWEEP_TAG} = '{sweep_dir}'")
        return (exp.experiment_id, runs[0].info.run_id) if runs else None

    def start(self, name: str, tags: Mapping[str, str] | None = None, sweep_dir: str | None = None) -> str | None:
        """Create the run (a child of the sweep's parent inside a sweep); fails before any work."""
        if not self.enabled:
            return None
        try:
            parent = os.environ.get(PARENT_RUN_ENV)
            exp_id = os.environ.get("MLFLOW_EXPERIMENT_ID")
            if not (parent and exp_id) and sweep_dir:
                found = self._sweep_parent(sweep_dir, (tags or {}).get("stage", name))
                exp_id, parent = found if found else (None, None)
            exp_id = exp_id or self.experiment_id()
            all_tags = {**source_tags(), "host": HOST, "pid": str(os.getpid()), **(tags or {})}
            global _orphans_closed
            if not (parent or _orphans_closed):  # once a process, and not in every job of a sweep (its parent did)
                _orphans_closed = True
                with contextlib.suppress(Exception):  # tidying earlier runs never stops this one
                    self.close_orphans()
            if parent:
                all_tags["mlflow.parentRunId"] = parent
            run = self.client().create_run(exp_id, run_name=name, tags=all_tags)
        except TrackingError:
            raise
        except Exception as e:  # noqa: BLE001
            raise TrackingError(
                f"cannot open a run in {self.uri} ({type(e).__name__}: {str(e)[:300]}); "
                "fix MLFLOW_TRACKING_URI (or tracking.uri), or run with tracking.enabled=false"
            ) from None
        self.run_id = run.info.run_id
        return self.run_id

    def close_orphans(self) -> list[str]:
        """End FAILED this host's RUNNING runs whose process is gone; their ids."""
        client, closed = self.client(), []
        ids = [e.experiment_id for e in client.search_experiments(max_results=50000)]
        if not ids:
            return closed
        for run in self.search_all_runs(ids, filter_string=f"attributes.status = 'RUNNING' and tags.host = '{HOST}'"):
            pid = run.data.tags.get("pid", "")
            if pid.isdigit() and int(pid) != os.getpid() and not pid_alive(int(pid)):
                self.end_run(run.info.run_id, "FAILED", f"a later run: its process {pid} on {HOST} had ended without closing it")
                closed.append(run.info.run_id)
        if closed:
            log.warning("tracking: closed %d run(s) left RUNNING by processes that ended (FAILED): %s", len(closed), ", ".join(closed))
        return closed

    def end_run(self, run_id: str, status: str, why: str) -> None:
        """End another process's run (left RUNNING when it died) with `status`, saying who
        ended it and why in its `ended_by` tag."""
        client = self.client()
        client.set_tag(run_id, "ended_by", why)
        client.set_terminated(run_id, status=status)

    def end(self, status: str = "FINISHED") -> None:
        if self.enabled and self.run_id:
            self._call(f"run status {status}", lambda c: c.set_terminated(self.run_id, status=status))

    @contextlib.contextmanager
    def run(self, name: str, tags: Mapping[str, str] | None = None, sweep_dir: str | None = None) -> Iterator["Tracker"]:
        """Open a run; `sweep_dir` (a multirun job's) makes it a child of that sweep's parent run.
        Ends it FINISHED, FAILED on an exception, KILLED on Ctrl-C or SIGTERM."""
        self.start(name, tags, sweep_dir)
        status = "FAILED"
        try:
            yield self
            status = "FINISHED"
        except (KeyboardInterrupt, Terminated):
            status = "KILLED"
            raise
        finally:
            self.end(status)
            self.report_losses()

    def _call(self, what: str, fn) -> None:
        """Run one logging call; after the first failure, skip and remember the rest."""
        if not (self.enabled and self.run_id):
            return
        if self.lost:
            self.not_logged.append(what)
            return
        try:
            fn(self.client())
        except Exception as e:  # noqa: BLE001 - whatever the store raises, local outputs must survive
            self.not_logged.append(what)
            if getattr(e, "error_code", None) in REFUSED_CODES:  # it answered: skip this call, keep tracking
                log.warning("tracking: %s refused %s (%s)", self.uri, what, str(e)[:200])
                return
            self.lost = f"{type(e).__name__}: {str(e)[:200]}"
            log.warning("tracking: %s stopped answering (%s); the run goes on with local outputs only", self.uri, self.lost)

    def report_losses(self) -> None:
        if self.not_logged:
            log.warning(
                "tracking: not logged to %s for run %s: %s. Every local output is kept (metrics.json, figures, data).",
                self.uri, self.run_id, "; ".join(self.not_logged),
            )  # fmt: skip

    def search_all_runs(self, experiment_ids: list[str], filter_string: str = "") -> list:
        """Every matching run, page by page (one page holds at most 1,000)."""
        client, runs, token = self.client(), [], None
        while True:
            page = client.search_runs(experiment_ids, filter_string=filter_string, max_results=1000, page_token=token)
            runs.extend(page)
            token = page.token
            if not token:
                return runs

    def log_params(self, params: Mapping) -> None:
        if not self.enabled:
            return
        from mlflow.entities import Param

        flat = {k: ("" if v is None else v) for k, v in _flatten(params).items()}
        items = [Param(k, str(v)[:6000]) for k, v in flat.items()]
        for i in range(0, len(items), 100):
            chunk = items[i : i + 100]
            self._call(f"{len(chunk)} params", lambda c, chunk=chunk: c.log_batch(self.run_id, params=chunk))

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        if not self.enabled:
            return
        from mlflow.entities import Metric

        now_ms = int(time.time() * 1000)
        numeric = {k: float(v) for k, v in metrics.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
        items = [Metric(k, v, now_ms, step or 0) for k, v in numeric.items()]
        for i in range(0, len(items), 1000):
            chunk = items[i : i + 1000]
            label = f"metrics at step {step}" if step is not None else f"{len(chunk)} metrics"
            self._call(label, lambda c, chunk=chunk: c.log_batch(self.run_id, metrics=chunk))

    def log_artifact(self, path: Path | str, artifact_path: str | None = None) -> None:
        if Path(path).exists():
            where = f"{artifact_path}/" if artifact_path else ""
            self._call(f"artifact {where}{Path(path).name}", lambda c: c.log_artifact(self.run_id, str(path), artifact_path))

    def log_artifacts(self, folder: Path | str, artifact_path: str) -> None:
        self._call(f"artifacts {artifact_path}/", lambda c: c.log_artifacts(self.run_id, str(folder), artifact_path))

    def register(self, name: str, artifact_path: str) -> str | None:
        """Register this run's `artifact_path` as a new version of model `name`; the version."""
        versions = []

        def register(c) -> None:
            try:
                c.create_registered_model(name)
            except Exception:  # noqa: BLE001 - it exists already
                pass
            source = f"{c.get_run(self.run_id).info.artifact_uri.rstrip('/')}/{artifact_path}"
            versions.append(c.create_model_version(name, source=source, run_id=self.run_id).version)

        self._call(f"model version of {name}", register)
        return str(versions[0]) if versions else None

    def set_tags(self, tags: Mapping[str, str]) -> None:
        for k, v in tags.items():
            self._call(f"tag {k}", lambda c, k=k, v=v: c.set_tag(self.run_id, k, str(v)))
