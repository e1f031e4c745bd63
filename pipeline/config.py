"""Structured configs: the schema of `conf/`, registered in Hydra's ConfigStore.

Hydra merges the YAML files onto these dataclasses in struct mode, so a misspelt key fails
at composition naming the key. `validate(cfg)` then refuses keys the schema does not have
however they were added (`+spead=20` passes Hydra's struct check), builds the dataclasses
(running each `__post_init__` range check), refuses any number that is not finite, and raises
`ConfigError` naming the dotted key. Every stage calls it before doing any work.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from hydra.core.config_store import ConfigStore
from omegaconf import II, MISSING, DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from pipeline.errors import ConfigError
from pipeline.sim.config import SPEEDS_MPS, ScenarioConfig, moved_key_message
from pipeline.sim.families import FAMILIES

REPO_ROOT = Path(__file__).resolve().parents[1]


def _hydra_output_dir() -> str:
    """The job's output folder; also resolvable where Hydra has not made it yet (`--cfg job
    --resolve`, `--info`), where `${hydra:runtime.output_dir}` fails."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    hc = HydraConfig.get()
    out = OmegaConf.select(hc, "runtime.output_dir", default=None, throw_on_missing=False)
    if out:
        return str(out)
    return f"{hc.sweep.dir}/{hc.sweep.subdir}" if hc.mode == RunMode.MULTIRUN else str(hc.run.dir)


def _register_resolvers() -> None:
    if not OmegaConf.has_resolver("repo"):
        OmegaConf.register_new_resolver("repo", lambda: str(REPO_ROOT))
    if not OmegaConf.has_resolver("hydra_output_dir"):
        OmegaConf.register_new_resolver("hydra_output_dir", _hydra_output_dir)
    if not OmegaConf.has_resolver("env_or"):
        # like oc.env with a default, but an empty variable counts as unset
        OmegaConf.register_new_resolver("env_or", lambda name, default: os.environ.get(name) or default)
    if not OmegaConf.has_resolver("run_tag"):
        # a random tag, drawn once per run (cached like Hydra's `now`, and copied to sweep jobs):
        # two runs started in the same second never share a run or sweep folder
        OmegaConf.register_new_resolver("run_tag", lambda: secrets.token_hex(3), use_cache=True)


_register_resolvers()


def _check(condition: bool, key: str, message: str) -> None:
    if not condition:
        raise ConfigError(f"{key}: {message}")


@dataclass
class PathsConfig:
    """Every location a stage reads or writes. Relative paths are taken from the repo root."""

    data_dir: str = "${repo:}/data"
    output_dir: str = "${repo:}/outputs"
    run_dir: str = "${hydra_output_dir:}"  # where metrics.json and figures of this run go
    warmup_buffer: str = "${paths.data_dir}/warmup.parquet"
    experience_dir: str = "${paths.data_dir}/experience"
    experience_file: str = (
        "${paths.experience_dir}/${planner.name}-${predictor.kind}-${scenario.family}-v${speed}-n${n}-h${h}-seed${seed}.parquet"
    )
    models_dir: str = "${paths.output_dir}/models"


@dataclass
class PredictorConfig:
    """A state predictor and how it is trained (the same for f_CAV and f_HDV)."""

    kind: str = "linreg"  # linreg | fcn | lstm (pipeline.predictors.models.MODELS)
    hidden: int = 64  # hidden units of fcn / lstm
    epochs: int = 30
    batch_size: int = 256
    lr: float = 3e-3
    weight_decay: float = 0.0
    val_fraction: float = 0.2  # share of episodes held out for validation
    artifact: str = "${paths.models_dir}/${predictor.kind}"  # folder holding cav.pt and hdv.pt
    source: Optional[str] = None  # load from tracking instead: a run id, runs:/<id>/model, models:/<name>/<version> or @<alias>

    def __post_init__(self) -> None:
        from pipeline.predictors.models import MODELS

        _check(self.kind in MODELS, "predictor.kind", f"must be one of {sorted(MODELS)}, got {self.kind!r}")
        _check(self.hidden > 0, "predictor.hidden", f"must be positive, got {self.hidden}")
        _check(self.epochs > 0, "predictor.epochs", f"must be positive, got {self.epochs}")
        _check(self.batch_size > 0, "predictor.batch_size", f"must be positive, got {self.batch_size}")
        _check(self.lr > 0 and math.isfinite(self.lr), "predictor.lr", f"must be positive, got {self.lr}")
        _check(self.weight_decay >= 0, "predictor.weight_decay", f"must be >= 0, got {self.weight_decay}")
        _check(0 < self.val_fraction < 1, "predictor.val_fraction", f"must lie in (0, 1), got {self.val_fraction}")


COST_DEFAULTS = {"T_safe": 5.0, "d_s": 0.5, "lambda": 1.0, "discount": 0.99, "edge_margin_m": 1.5, "circles": 3}
"""The TTC cost's keys (planner.cost.*): T_safe [s], d_s [m], lambda, discount, edge_margin_m
[m], circles (per vehicle footprint). See pipeline.planning.cost. Our defaults cover each car
with 3 circles; the authors' single-circle values (d_s 2 m, lambda 0.3, circles 1) are in
conf/planner/mpc_paper.yaml."""


@dataclass
class PlannerConfig:
    """How the CAV is driven; `kind` picks the builder in pipeline.planning.agents.PLANNERS."""

    name: str = "mpc"  # the config option's name, for tracking (mpc, cem, oracle, noop, brake, idm)
    kind: str = "mpc"  # mpc | oracle | noop | brake | idm
    optimizer: str = "random_shooting"  # random_shooting | cem (pipeline.planning.optimizers)
    n: int = II("n")  # sampled action sequences per decision (per CEM iteration)
    h: int = II("h")  # planning horizon [steps]
    constant_candidates: bool = False  # also score the 9 hold-one-action sequences
    tail_steps: int = 0  # [steps] keep/keep rollout after the plan, scored too (0: the paper)
    cem_iterations: int = 3
    cem_alpha: float = 0.1  # weight kept on the previous distribution when CEM refits
    brake_ttc_s: float = 1.5  # [s] brake baseline: full brake below this TTC to a vehicle ahead
    idm_accel_deadband_mps2: float = 0.5  # [m/s^2] idm baseline: no pedal within +-this
    cost: dict = field(default_factory=lambda: dict(COST_DEFAULTS))

    def __post_init__(self) -> None:
        from pipeline.planning.agents import PLANNERS
        from pipeline.planning.optimizers import OPTIMIZERS

        _check(self.kind in PLANNERS, "planner.kind", f"must be one of {sorted(PLANNERS)}, got {self.kind!r}")
        _check(self.optimizer in OPTIMIZERS, "planner.optimizer", f"must be one of {sorted(OPTIMIZERS)}, got {self.optimizer!r}")
        if not isinstance(self.n, str):  # a str is the schema's unresolved ${n} / ${h}
            _check(self.n > 0, "planner.n", f"must be positive, got {self.n}")
            _check(self.h > 0, "planner.h", f"must be positive, got {self.h}")
        _check(self.tail_steps >= 0, "planner.tail_steps", f"must be >= 0, got {self.tail_steps}")
        _check(self.cem_iterations > 0, "planner.cem_iterations", f"must be positive, got {self.cem_iterations}")
        _check(0 <= self.cem_alpha < 1, "planner.cem_alpha", f"must lie in [0, 1), got {self.cem_alpha}")
        _check(self.brake_ttc_s > 0, "planner.brake_ttc_s", f"must be positive, got {self.brake_ttc_s}")
        unknown = sorted(set(self.cost) - set(COST_DEFAULTS))
        _check(not unknown, "planner.cost", f"unknown key(s) {unknown}; valid: {sorted(COST_DEFAULTS)}")
        self.cost = {**COST_DEFAULTS, **{k: float(v) for k, v in self.cost.items()}}
        for key in ("T_safe", "d_s", "edge_margin_m"):
            _check(self.cost[key] > 0, f"planner.cost.{key}", f"must be positive, got {self.cost[key]}")
        _check(self.cost["lambda"] >= 0, "planner.cost.lambda", f"must be >= 0, got {self.cost['lambda']}")
        _check(float(self.cost["circles"]).is_integer() and self.cost["circles"] >= 1, "planner.cost.circles", f"must be an integer >= 1, got {self.cost['circles']}")
        _check(0 < self.cost["discount"] <= 1, "planner.cost.discount", f"must lie in (0, 1], got {self.cost['discount']}")


@dataclass
class TrackingConfig:
    """MLflow: URI from MLFLOW_TRACKING_URI when set, else a sqlite file under paths.output_dir."""

    enabled: bool = True
    experiment: str = "crash-avoidance"
    uri: str = "${env_or:MLFLOW_TRACKING_URI,sqlite:///${paths.output_dir}/mlflow.db}"
    artifact_root: str = "${paths.output_dir}/mlartifacts"  # for experiments this project creates


@dataclass
class WarmupConfig:
    """warmup_collect: which speeds and families its random-action episodes cycle through
    (default: the paper's speeds and every registered family, in registry order)."""

    speeds: list[float] = field(default_factory=lambda: list(SPEEDS_MPS))
    families: list[str] = field(default_factory=lambda: list(FAMILIES))

    def __post_init__(self) -> None:
        _check(len(self.speeds) > 0, "warmup.speeds", "must not be empty")
        for s in self.speeds:
            _check(s > 0, "warmup.speeds", f"speeds must be positive, got {s}")
        _check(len(self.families) > 0, "warmup.families", "must not be empty")
        for f in self.families:
            _check(f in FAMILIES, "warmup.families", f"must be among {tuple(FAMILIES)}, got {f!r}")


@dataclass
class ReportConfig:
    """report: which sweep to read (an MLflow experiment name); None = the newest sweep."""

    experiment: Optional[str] = None


@dataclass
class RetrainConfig:
    """retrain: how the predictors are refitted on warm-up + planning experience."""

    from_scratch: bool = False  # False: continue from the previous weights (and normalisation)
    epochs: int = 30  # epochs when continuing (from scratch: predictor.epochs)
    lr: float = 1e-3  # learning rate when continuing (from scratch: predictor.lr)
    artifact: str = "${predictor.artifact}-retrained"  # new folder; never the model a run used
    eval_episodes: int = II("episodes")  # success before/after, on the same seeds

    def __post_init__(self) -> None:
        _check(self.epochs > 0, "retrain.epochs", f"must be positive, got {self.epochs}")
        _check(self.lr > 0, "retrain.lr", f"must be positive, got {self.lr}")


@dataclass
class AppConfig:
    """The root config. The paper's names sit at the top; groups interpolate them."""

    speed: float = 20.0  # [m/s] initial average speed (paper: 15, 20, 25)
    n: int = 30  # sampled action sequences per decision
    h: int = 3  # planning horizon [steps of 0.05 s]
    episodes: int = 20  # episodes of the stage (warmup_collect: 50, plan_eval: 20)
    seed: int = 0
    window: int = 5  # history window of the predictors [steps] (paper: 5)
    stage: str = MISSING
    paths: PathsConfig = field(default_factory=PathsConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    predictor: PredictorConfig = field(default_factory=PredictorConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    warmup: WarmupConfig = field(default_factory=WarmupConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    record: bool = False  # plan_eval: save an animated GIF of the first episode
    report: ReportConfig = field(default_factory=ReportConfig)
    retrain: RetrainConfig = field(default_factory=RetrainConfig)

    def __post_init__(self) -> None:
        _check(self.speed > 0, "speed", f"must be positive, got {self.speed}")
        _check(self.n > 0, "n", f"must be a positive integer, got {self.n}")
        _check(self.h > 0, "h", f"must be a positive integer, got {self.h}")
        _check(self.episodes > 0, "episodes", f"must be a positive integer, got {self.episodes}")
        _check(self.window > 0, "window", f"must be a positive integer, got {self.window}")
        _check(self.seed >= 0, "seed", f"must be >= 0, got {self.seed}")


def register_configs() -> None:
    cs = ConfigStore.instance()
    # one root schema: its typed fields check every group option merged onto them, and no
    # internal `*_schema` entry shows up (or can be picked) as a group option
    cs.store(name="app_schema", node=AppConfig)


register_configs()


def _unknown_keys(node: DictConfig, prefix: str = "") -> None:
    """Refuse keys of a schema-typed node that its dataclass does not declare."""
    schema = OmegaConf.get_type(node)
    if schema is None or not dataclasses.is_dataclass(schema):
        return
    fields = [f.name for f in dataclasses.fields(schema)]
    for key in node.keys():
        dotted = f"{prefix}{key}"
        if key not in fields:
            if prefix == "scenario." and moved_key_message(str(key), prefix):
                raise ConfigError(moved_key_message(str(key), prefix))
            hint = difflib.get_close_matches(str(key), fields, n=1)
            near = f"; did you mean `{prefix}{hint[0]}`?" if hint else f"; valid keys here: {sorted(fields)}"
            raise ConfigError(f"{dotted}: unknown key (not in the {schema.__name__} schema){near}")
        child = node._get_node(key)
        if isinstance(child, DictConfig) and not child._is_missing() and not child._is_none():
            _unknown_keys(child, f"{dotted}.")


def check_overrides(overrides: list[str]) -> None:
    """Refuse command-line overrides of a flat family key (`scenario.cut_in_brake_mps2=4`),
    naming where it lives now. Hydra's own error would only say the key is not in the schema."""
    for override in overrides:
        key = override.split("=", 1)[0].lstrip("+~")
        if key.startswith("scenario.") and key.count(".") == 1:
            message = moved_key_message(key.removeprefix("scenario."), "scenario.")
            if message:
                raise ConfigError(message)


def _non_finite(value, key: str) -> None:
    """Refuse NaN and infinities anywhere in the validated config tree."""
    if isinstance(value, bool):
        return
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{key}: must be a finite number, got {value}")
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            _non_finite(getattr(value, f.name), f"{key}.{f.name}" if key else f.name)
    elif isinstance(value, dict):
        for k, v in value.items():
            _non_finite(v, f"{key}.{k}")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _non_finite(v, f"{key}[{i}]")


def validate(cfg: DictConfig) -> AppConfig:
    """Resolve and range-check a composed config; raise ConfigError naming the key."""
    _unknown_keys(cfg)
    try:
        OmegaConf.resolve(cfg)
        obj = OmegaConf.to_object(cfg)
    except ConfigError:
        raise
    except OmegaConfBaseException as e:  # wrong type, missing value, unknown key
        key = getattr(e, "full_key", None) or "config"
        message = getattr(e, "msg", None) or str(e).splitlines()[0]
        raise ConfigError(f"{key}: {message}") from None
    except ValueError as e:  # a __post_init__ check raised without the group prefix
        raise ConfigError(str(e)) from None
    if not isinstance(obj, AppConfig):
        raise ConfigError("the config root is not an AppConfig (missing `app_schema` in defaults?)")
    _non_finite(obj, "")
    return obj


def portable_path(path: str | Path) -> str:
    """`path` relative to the repo when inside it: what goes into hashed outputs must not
    depend on where the repo was cloned."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def recorded_config(app: AppConfig, stage: str) -> dict:
    """The config as recorded inside outputs (buffer metadata): everything that shapes the
    data, without machine-specific locations and tracking (two clones give identical files)."""
    values = dataclasses.asdict(app)
    for key in ("paths", "tracking", "report", "record"):
        values.pop(key, None)
    values["predictor"].pop("artifact", None)
    values["retrain"].pop("artifact", None)
    return {**values, "stage": stage}
