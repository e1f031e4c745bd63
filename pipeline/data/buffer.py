"""Transition buffers: one parquet file of vehicle states, one row per vehicle per step.

Schema (`SCHEMA`, checked on every write and read):

| column | type | meaning |
|---|---|---|
| episode | int64 | episode index, unique within the file |
| seed | int64 | reset seed of the episode |
| family | string | scenario family the episode drew |
| speed | float64 | nominal initial speed of the episode [m/s] |
| step | int32 | step within the episode (0 = after reset) |
| vehicle_id | int32 | id of the vehicle within the episode (0-3: the roles below; 4...: background traffic); a step has a row for the CAV and for each HDV the CAV observed |
| role | string | cav, at_fault, lead, follower or traffic |
| x, y | float64 | position [m] |
| vx, vy | float64 | velocity [m/s] |
| ax, ay | float64 | acceleration [m/s^2] |
| action | int16 | the CAV's discrete action taken at this step; -1 for HDVs and the last step |
| throttle, steering, brake | float64 | the CAV's commands resulting from `action` (applied from this step to the next); 0 for HDVs |
| collision | string | on an episode's last step: what the CAV hit, "" if nothing |
| scenario_params | string | JSON of the episode's `info["scenario_params"]` (what it drew: family, speeds, every behaviour parameter), same on every row of the episode |

R_CAV (X_t, A_t, X_t+1) and R_HDV (X_t, X_t+1) windows are built from consecutive steps of
one (episode, vehicle_id) by `pipeline.data.windows`; `episode_params` reads back what each
episode drew. The parquet metadata records the
config that made the file (`pipeline.config`, JSON) and the schema version.

Writes are atomic (`pipeline.io.publish`: temporary file in the same folder, then one rename):
an interrupted stage never leaves a partial buffer. Reading a missing, truncated, empty or
wrong-schema file, or one with non-finite numbers, raises `BufferFileError` naming the file and
the problem; writing non-finite numbers is refused the same way.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.errors import UserError
from pipeline.io import publish
from pipeline.sim.actions import N_ACTIONS

SCHEMA_VERSION = "2"  # 2: scenario_params

SCHEMA = pa.schema(
    [
        ("episode", pa.int64()),
        ("seed", pa.int64()),
        ("family", pa.string()),
        ("speed", pa.float64()),
        ("step", pa.int32()),
        ("vehicle_id", pa.int32()),
        ("role", pa.string()),
        ("x", pa.float64()),
        ("y", pa.float64()),
        ("vx", pa.float64()),
        ("vy", pa.float64()),
        ("ax", pa.float64()),
        ("ay", pa.float64()),
        ("action", pa.int16()),
        ("throttle", pa.float64()),
        ("steering", pa.float64()),
        ("brake", pa.float64()),
        ("collision", pa.string()),
        ("scenario_params", pa.string()),
    ]
)
COLUMNS = tuple(SCHEMA.names)
FLOAT_COLUMNS = tuple(f.name for f in SCHEMA if pa.types.is_floating(f.type))


class BufferFileError(UserError, RuntimeError):
    """A buffer file is missing, unreadable or does not follow the schema; names the file."""


def _check_schema(schema: pa.Schema, path: Path) -> None:
    fields = {f.name: f.type for f in schema}
    missing = [name for name in COLUMNS if name not in fields]
    if missing:
        raise BufferFileError(f"{path}: missing column(s) {missing} (expected the transition schema, {COLUMNS})")
    wrong = [
        f"{f.name} is {fields[f.name]}, expected {f.type}"
        for f in SCHEMA
        if not (fields[f.name] == f.type or (pa.types.is_string(f.type) and pa.types.is_large_string(fields[f.name])))
    ]
    if wrong:
        raise BufferFileError(f"{path}: wrong column type(s): {'; '.join(wrong)}")
    extra = sorted(set(fields) - set(COLUMNS))
    if extra:
        raise BufferFileError(f"{path}: unexpected column(s) {extra}")


def _check_finite(table: pa.Table, path: Path, verb: str) -> None:
    """Refuse NaN, infinite or null values in any float column, naming the column and the count."""
    bad = {}
    for name in FLOAT_COLUMNS:
        values = table[name].to_numpy()  # nulls come back as NaN
        count = int((~np.isfinite(values)).sum())
        if count:
            bad[name] = count
    if bad:
        detail = ", ".join(f"{name}: {count} of {table.num_rows} rows" for name, count in bad.items())
        raise BufferFileError(f"{path}: {verb}, non-finite values (NaN or inf) in {detail}")


def to_table(df: pd.DataFrame, config: dict | None = None, *, path: Path | str = "<table>") -> pa.Table:
    """The DataFrame as an Arrow table in the schema (column order fixed), with metadata."""
    path = Path(path)
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise BufferFileError(f"{path}: cannot write, missing column(s) {missing}")
    extra = sorted(set(df.columns) - set(COLUMNS))
    if extra:
        raise BufferFileError(f"{path}: cannot write, unexpected column(s) {extra}")
    try:
        table = pa.Table.from_pandas(df[list(COLUMNS)], schema=SCHEMA, preserve_index=False)
    except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, ValueError) as e:
        raise BufferFileError(f"{path}: cannot write, a column does not fit the schema: {e}") from None
    _check_finite(table, path, "cannot write")
    meta = {
        b"pipeline.schema_version": SCHEMA_VERSION.encode(),
        b"pipeline.config": json.dumps(config or {}, default=str).encode(),
    }
    return table.replace_schema_metadata({**(table.schema.metadata or {}), **meta})


def write_buffer(df: pd.DataFrame, path: Path | str, config: dict | None = None, *, exclusive: bool = False) -> Path:
    """Write transitions atomically; `config` (JSON-able) goes into the file's metadata.
    `exclusive`: never overwrite, take `name-2.parquet`, `name-3.parquet`... instead.
    Returns the path written."""
    path = Path(path)
    table = to_table(df, config, path=path)
    with publish(path, exclusive=exclusive) as out:
        pq.write_table(table, out.tmp)
    return out.path


def read_buffer(path: Path | str, *, made_by: str = "warmup_collect") -> pd.DataFrame:
    """Read and check a buffer file. `made_by` names the stage to run if the file is missing."""
    path = Path(path)
    check_buffer_file(path, made_by=made_by)
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as e:
        raise BufferFileError(f"{path}: not a readable parquet file (truncated or corrupt?): {e}") from None
    _check_schema(table.schema, path)
    version = (table.schema.metadata or {}).get(b"pipeline.schema_version", b"").decode()
    if version != SCHEMA_VERSION:
        raise BufferFileError(f"{path}: schema version {version or 'absent'!r}, expected {SCHEMA_VERSION!r}")
    _check_finite(table, path, "refused")
    df = table.to_pandas()
    _check_integrity(df, path)
    return df


def _check_integrity(df: pd.DataFrame, path: Path) -> None:
    """Each (episode, step, vehicle) has one row, every action is one of the N_ACTIONS (or -1),
    each episode's steps are contiguous, and each episode has one `scenario_params` that is a
    JSON object: duplicated rows, repeated episode ids or dropped steps would train without a
    word on wrong data (a window spanning a gap)."""
    repeated = int(df.duplicated(["episode", "step", "vehicle_id"]).sum())
    if repeated:
        raise BufferFileError(f"{path}: {repeated} rows repeat an (episode, step, vehicle_id) of another row; refused")
    per_episode = df.groupby("episode")["scenario_params"].nunique()
    if (per_episode > 1).any():
        raise BufferFileError(f"{path}: episode {int(per_episode[per_episode > 1].index[0])} has several scenario_params "
                              "(two episodes under one id?); refused")  # fmt: skip
    actions = df["action"].to_numpy()
    outside = (actions < -1) | (actions >= N_ACTIONS)  # the discrete actions, -1 for HDVs and the last step
    if outside.any():
        raise BufferFileError(f"{path}: {int(outside.sum())} rows hold an action outside -1..{N_ACTIONS - 1} (e.g. {int(actions[outside][0])}); refused")
    steps = df.groupby("episode")["step"]
    gaps = (steps.max() - steps.min() + 1) != steps.nunique()
    if gaps.any():
        raise BufferFileError(f"{path}: episode {int(gaps[gaps].index[0])} has missing steps (its steps are not contiguous); refused")
    for text in df["scenario_params"].drop_duplicates():
        try:
            ok = isinstance(json.loads(text), dict)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise BufferFileError(f"{path}: scenario_params {str(text)[:60]!r} is not a JSON object; refused")


def check_buffer_file(path: Path | str, *, made_by: str = "warmup_collect", min_episodes: int = 1) -> Path:
    """Cheap checks before any work: the buffer exists, is a file, is parquet, has rows (and
    at least `min_episodes` episodes: training splits by episode)."""
    path = Path(path)
    if path.is_dir():
        raise BufferFileError(f"{path}: is a folder, expected a parquet buffer file (written by the `{made_by}` stage)")
    if not path.exists():
        raise BufferFileError(f"{path}: no such buffer file (it is written by the `{made_by}` stage)")
    if path.stat().st_size == 0:
        raise BufferFileError(f"{path}: is an empty (0-byte) file, not a parquet buffer; rerun the `{made_by}` stage")
    try:
        rows = pq.read_metadata(path).num_rows
    except (pa.ArrowException, OSError) as e:
        raise BufferFileError(f"{path}: not a readable parquet file (truncated or corrupt?): {e}") from None
    if rows == 0:
        raise BufferFileError(f"{path}: holds no transitions (0 rows); rerun the `{made_by}` stage")
    _check_schema(pq.read_schema(path), path)
    if min_episodes > 1:
        cav = pq.read_table(path, columns=["episode", "role"]).to_pandas()
        episodes = cav.loc[cav["role"] == "cav", "episode"].nunique()
        if episodes < min_episodes:
            raise BufferFileError(
                f"{path}: holds {episodes} episode(s) with CAV rows; training needs at least {min_episodes} "
                f"(a validation split by episode); rerun `{made_by}` with more episodes"
            )
    return path


def buffer_config(path: Path | str) -> dict:
    """The config recorded in a buffer file's metadata: data, refused naming the file unless it
    is a JSON object (a list of family names stays a list of names)."""
    meta = pq.read_schema(path).metadata or {}
    try:
        config = json.loads(meta.get(b"pipeline.config", b"{}"))
    except ValueError as e:
        raise BufferFileError(f"{path}: the config recorded in its metadata is not JSON ({e}); rewrite the buffer") from None
    is_object = isinstance(config, dict)
    warmup = config.get("warmup") if is_object else None  # None: absent or null, none recorded
    families = warmup.get("families") if isinstance(warmup, dict) else None
    objects = is_object and isinstance(config.get("scenario", {}), dict) and (warmup is None or isinstance(warmup, dict))
    names = families is None or (isinstance(families, list) and all(isinstance(f, str) for f in families))
    if not (objects and names):
        raise BufferFileError(f"{path}: the config recorded in its metadata is not a config (a JSON object with "
                              "`scenario` and `warmup` objects, `warmup.families` a list of names); rewrite the buffer")  # fmt: skip
    return config


PHYSICS_KEYS = ("friction_coefficient", "sensor_noise_pos_m", "sensor_noise_vel_mps")
"""Scenario keys that change what a transition means: buffers merged for training must agree."""


def recorded_families(config: dict) -> set[str] | None:
    """The families a buffer's episodes were drawn from (a warm-up cycles `warmup.families`,
    a planning run draws `scenario.family`, all of them for `mixed`); None if not recorded."""
    from pipeline.sim.families import MIXED, stochastic_families

    if config.get("stage") == "warmup_collect" and "families" in (config.get("warmup") or {}):
        return set(config["warmup"]["families"])
    family = (config.get("scenario") or {}).get("family")
    if family is None:
        return None
    return set(stochastic_families()) if family == MIXED else {family}


def check_same_scenario(paths, scenario, mix: bool = False) -> None:
    """Every buffer in `paths` was recorded with the scenario's friction and sensor noise and
    with the families this run draws (a buffer without a recorded config is taken as it is);
    refused naming the file and the key, unless `mix` (retrain.mix=true) says to merge anyway."""
    if mix:
        return
    from pipeline.sim.families import MIXED, stochastic_families

    families = set(stochastic_families()) if scenario.family == MIXED else {scenario.family}
    hint = "; merge only experience of the same road, sensors and families (or set retrain.mix=true)"
    for path in paths:
        config = buffer_config(path)
        recorded = config.get("scenario") or {}
        for key in PHYSICS_KEYS:
            if key in recorded and recorded[key] != getattr(scenario, key):
                raise BufferFileError(f"{path}: recorded with scenario.{key}={recorded[key]}, but this run has "
                                      f"scenario.{key}={getattr(scenario, key)}{hint}")  # fmt: skip
        theirs = recorded_families(config)
        if theirs is not None and theirs != families:
            raise BufferFileError(f"{path}: recorded on the families {sorted(theirs)}, but this run draws "
                                  f"{sorted(families)} (scenario.family={scenario.family}){hint}")  # fmt: skip


def episode_params(df: pd.DataFrame) -> dict[int, dict]:
    """episode -> its `scenario_params` (the dict `info["scenario_params"]` held at reset)."""
    firsts = df.drop_duplicates("episode")
    return {int(e): json.loads(p) for e, p in zip(firsts["episode"], firsts["scenario_params"])}


def read_buffers(paths, *, made_by: str = "warmup_collect") -> pd.DataFrame:
    """Read several buffers into one frame; episodes are renumbered to stay unique."""
    frames = [read_buffer(path, made_by=made_by) for path in paths]
    if not frames:
        raise BufferFileError("no buffer files given")
    return renumbered(frames)


def renumbered(frames: list[pd.DataFrame]) -> pd.DataFrame:
    """Transition frames as one frame, each frame's episodes numbered on after the last one's."""
    parts, offset = [], 0
    for df in frames:
        if len(df):
            df = df.assign(episode=df["episode"] + offset)
            offset = int(df["episode"].max()) + 1
        parts.append(df)
    return pd.concat(parts, ignore_index=True)
