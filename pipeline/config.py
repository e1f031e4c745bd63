"""Structured configs: the schema of `conf/`, registered in Hydra's ConfigStore.

Hydra merges the YAML files onto these dataclasses in struct mode, so a misspelt key fails
at composition naming the key. `validate(cfg)` then refuses keys the schema does not have
however they were added (`+spead=20` passes Hydra's struct check), builds the dataclasses
(running each `__post_init__` range check), refuses any number that is not finite, and raises
`ConfigError` naming the dotted key. Every stage calls it before doing any work.
"""

from __future__ import annotations

import dataclasses
import math
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path
import re
from typing import Annotated, Any, Dict, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import II, MISSING, DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from pipeline.checks import AT_LEAST_ONE, NON_NEGATIVE, OPEN_FRACTION, POSITIVE, Rule, at_most, check_fields, check_numbers, one_of
from pipeline.errors import ConfigError, did_you_mean, nearest
from pipeline.sim.config import MAX_SPEED_MPS, SPEEDS_MPS, ScenarioConfig
from pipeline.sim.families import grid_families, stochastic_families

REPO_ROOT = Path(__file__).resolve().parents[1]
_NAME = re.compile(r"[A-Za-z0-9_.-]+")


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


PREDICTOR_CONF = REPO_ROOT / "conf" / "predictor"


def network_options() -> list[str]:
    """The predictor options an ensemble can be made of: conf/predictor/*.yaml, ensembles
    (options with a `base` key) excepted."""
    return sorted(p.stem for p in PREDICTOR_CONF.glob("*.yaml") if "base" not in OmegaConf.load(p))


def predictor_option(option: str, key: str) -> Any:
    """`${predictor_option:<option>,<key>}`: the value of `key` in conf/predictor/<option>.yaml.
    An ensemble (conf/predictor/ensemble.yaml) takes its members' `net` node and training
    defaults from its `predictor.base` option this way, so the resolved config that is recorded
    shows the network that ran, written once."""
    options = network_options()
    if option not in options:
        raise ConfigError(f"predictor.base: must be one of {options} (conf/predictor/<base>.yaml), got {option!r}")
    node = OmegaConf.load(PREDICTOR_CONF / f"{option}.yaml")
    if key not in node:
        raise ConfigError(f"predictor.base: conf/predictor/{option}.yaml has no `{key}` key")
    value = node[key]
    return OmegaConf.to_container(value) if isinstance(value, DictConfig) else value


def _register_resolvers() -> None:
    if not OmegaConf.has_resolver("repo"):
        OmegaConf.register_new_resolver("repo", lambda: str(REPO_ROOT))
    if not OmegaConf.has_resolver("hydra_output_dir"):
        OmegaConf.register_new_resolver("hydra_output_dir", _hydra_output_dir)
    if not OmegaConf.has_resolver("env_or"):
        # like oc.env with a default, but an empty variable counts as unset
        OmegaConf.register_new_resolver("env_or", lambda name, default: os.environ.get(name) or default)
    if not OmegaConf.has_resolver("predictor_option"):
        OmegaConf.register_new_resolver("predictor_option", predictor_option)
    if not OmegaConf.has_resolver("run_tag"):
        # a random tag, drawn once per run (cached like Hydra's `now`, and copied to sweep jobs):
        # two runs started in the same second never share a run or sweep folder
        OmegaConf.register_new_resolver("run_tag", lambda: secrets.token_hex(3), use_cache=True)


_register_resolvers()


def _check(condition: bool, key: str, message: str) -> None:
    """A check across fields, or of a value no `Rule` states (the field checks are declared)."""
    if not condition:
        raise ConfigError(f"{key}: {message}")


PLAIN_NAME = Rule(lambda v: bool(_NAME.fullmatch(v)), "be a plain name ([A-Za-z0-9_.-])", numeric=False)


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

    kind: Annotated[str, PLAIN_NAME] = "linreg"  # the pair's name: its folder and registered model (conf/predictor/<kind>.yaml)
    net: Optional[Dict[str, Any]] = None  # the network, a `_target_` node (pipeline.predictors.models); required
    epochs: Annotated[int, POSITIVE] = 30
    batch_size: Annotated[int, POSITIVE] = 256
    lr: Annotated[float, POSITIVE] = 3e-3
    weight_decay: Annotated[float, NON_NEGATIVE] = 0.0
    loss_steps: Annotated[int, POSITIVE, at_most(50)] = 1  # the loss of the model's own K-step rollout (1: one-step MSE); pipeline/predictors/trainer.py
    val_fraction: Annotated[float, OPEN_FRACTION] = 0.2  # share of episodes held out for validation
    artifact: str = "${paths.models_dir}/${predictor.kind}"  # folder holding cav.pt and hdv.pt
    source: Optional[str] = None  # load from tracking instead: a run id, runs:/<id>/model, models:/<name>/<version> or @<alias>
    # ensembles only (predictor=ensemble); a plain predictor keeps base None, members 1
    base: Optional[str] = None  # the members' network option (its `net` and training keys): linreg, fcn, lstm
    members: Annotated[int, AT_LEAST_ONE, at_most(64)] = 1  # networks, each fitted on its own bootstrap of the training windows
    probabilistic: bool = False  # each member a Gaussian head (mean, bounded log-variance; NLL loss, as PETS)

    def __post_init__(self) -> None:
        check_fields(self, "predictor.")
        if self.base is None:
            plain = "only an ensemble has it: use predictor=ensemble (with predictor.base=<network>)"
            _check(self.members == 1, "predictor.members", plain)
            _check(not self.probabilistic, "predictor.probabilistic", plain)
        else:
            options = network_options()
            _check(self.base in options, "predictor.base", f"must be one of {options}, got {self.base!r}")


@dataclass
class TrackingConfig:
    """MLflow: URI from MLFLOW_TRACKING_URI when set, else a sqlite file under paths.output_dir."""

    enabled: bool = True
    experiment: str = "crash-avoidance"
    uri: str = "${env_or:MLFLOW_TRACKING_URI,sqlite:///${paths.output_dir}/mlflow.db}"
    artifact_root: str = "${paths.output_dir}/mlartifacts"  # for experiments this project creates
    sweep_experiment: Optional[str] = None  # where a sweep's runs go; null: an experiment per sweep, named after its folder


@dataclass
class WarmupConfig:
    """warmup_collect: which speeds and families its random-action episodes cycle through
    (default: the paper's speeds and every stochastic family, in registry order)."""

    speeds: list[float] = field(default_factory=lambda: list(SPEEDS_MPS))
    families: list[str] = field(default_factory=lambda: list(stochastic_families()))

    def __post_init__(self) -> None:
        _check_speeds(self.speeds, "warmup.speeds")
        _check(len(self.families) > 0, "warmup.families", "must not be empty")
        for f in self.families:
            _check(f in stochastic_families(), "warmup.families", f"must be among {stochastic_families()}, got {f!r}")


def _check_speeds(speeds: list, key: str) -> None:
    """A list of scenario speeds: not empty, each in (0, MAX_SPEED_MPS] (a non-finite one is left
    to the finiteness check, which names its index)."""
    _check(len(speeds) > 0, key, "must not be empty")
    for v in speeds:
        _check(not math.isfinite(v) or 0 < v <= MAX_SPEED_MPS, key, f"speeds must be in (0, {MAX_SPEED_MPS:g}] m/s, got {v}")


@dataclass
class ReportConfig:
    """report: which sweep to read (an MLflow experiment name); None = the newest sweep."""

    experiment: Optional[str] = None
    page: Optional[str] = None  # also publish the tables and the heatmaps as <results_dir>/<page>.md; None: not published
    results_dir: str = "${repo:}/docs/results"

    def __post_init__(self) -> None:
        if self.page is not None:
            _check(bool(_NAME.fullmatch(self.page)), "report.page", f"must be a plain name, got {self.page!r}")


@dataclass
class RegulatoryConfig:
    """regulatory_report: which plan_eval sweeps to judge and against what."""

    experiments: list[str] = field(default_factory=list)  # MLflow sweep experiments; empty: the newest with configuration runs
    reference: str = "cc_driver"  # the configuration whose avoided cells are "preventable" (UN R157's C&C model)
    baseline: str = "keep"  # the configuration that must collide in every must-avoid cell (keep/keep)
    candidates: list[str] = field(default_factory=lambda: ["default"])  # configurations whose targets are checked
    results_dir: str = "${repo:}/docs/results"  # where the results page and its figures are published
    page: str = "regulatory"  # the results page's name (<results_dir>/<page>.md)

    def __post_init__(self) -> None:
        for key in ("reference", "baseline", "page"):
            _check(bool(_NAME.fullmatch(getattr(self, key))), f"regulatory.{key}", f"must be a plain name, got {getattr(self, key)!r}")
        _check(len(self.candidates) > 0, "regulatory.candidates", "must name at least one configuration")


@dataclass
class RetrainConfig:
    """retrain: how the predictors are refitted on warm-up + planning experience."""

    from_scratch: bool = False  # False: continue from the previous weights (and normalisation)
    epochs: Annotated[int, POSITIVE] = 30  # epochs when continuing (from scratch: predictor.epochs)
    lr: Annotated[float, POSITIVE] = 1e-3  # learning rate when continuing (from scratch: predictor.lr)
    artifact: str = "${predictor.artifact}-retrained"  # new folder; never the model a run used
    replace: bool = False  # true: swap the new pair in at `artifact` (atomically) instead of taking the next free name
    mix: bool = False  # true: merge experience recorded on another road, sensors or family set (refused otherwise)
    eval_episodes: int = II("episodes")  # success before/after, on the same seeds (0: not measured)
    rounds: Annotated[int, NON_NEGATIVE] = 1  # collect-and-refit rounds (0: refit once on paths.experience_dir)
    collect_episodes: Annotated[int, POSITIVE] = 30  # episodes a round collects at each collection speed
    collect_speeds: list[float] = field(default_factory=lambda: list(SPEEDS_MPS))  # [m/s]
    collect_seed: Annotated[int, NON_NEGATIVE] = 100  # round k collects with seed collect_seed + k (not an evaluation seed)
    jobs: Annotated[int, POSITIVE] = 2  # processes collecting the speeds in parallel

    def __post_init__(self) -> None:
        check_fields(self, "retrain.")
        _check_speeds(self.collect_speeds, "retrain.collect_speeds")
        if isinstance(self.eval_episodes, int):  # (an interpolation while the schema is registered)
            _check(self.eval_episodes >= 0, "retrain.eval_episodes", f"must be 0 (skip) or a positive integer, got {self.eval_episodes}")


VALUE_KINDS = ("mc", "fitted_q")


@dataclass
class ValueConfig:
    """train_value: the learned terminal value (pipeline/value) and how it is trained; a planner
    uses it through its `terminal_value` node (+planner/terminal_value=learned)."""

    artifact: str = "${paths.models_dir}/value"  # folder holding value.pt and manifest.json
    warmup: bool = True  # learn from the warm-up buffer (random actions)
    experience: bool = True  # learn from every planning experience buffer in paths.experience_dir
    discount: Annotated[float, OPEN_FRACTION] = 0.98  # [per step of 0.05 s] of the remaining cost the value predicts
    crash_cost: Annotated[float, NON_NEGATIVE] = 1.0e6  # [cost units] what a crash costs, once (the crash term's weight)
    vehicles: Annotated[int, AT_LEAST_ONE, at_most(64)] = 6  # HDV slots of the features, nearest first
    kind: Annotated[str, one_of(*VALUE_KINDS)] = "mc"  # mc: the realised remaining cost (Monte Carlo); fitted_q: Q over the 9 actions by fitted Q iteration, V = min over them
    iterations: Annotated[int, AT_LEAST_ONE, at_most(1000)] = 20  # fitted_q: Bellman backups (the epochs are shared among them and the Monte Carlo start)
    hidden: Annotated[int, POSITIVE, at_most(8192)] = 64  # units per hidden layer (two layers)
    members: Annotated[int, AT_LEAST_ONE, at_most(32)] = 3  # networks, each on its own bootstrap of the training rows
    epochs: Annotated[int, POSITIVE] = 60
    batch_size: Annotated[int, POSITIVE] = 256  # [rows]
    lr: Annotated[float, POSITIVE] = 1e-3
    weight_decay: Annotated[float, NON_NEGATIVE] = 1e-5
    val_fraction: Annotated[float, OPEN_FRACTION] = 0.2  # share of episodes held out for validation

    def __post_init__(self) -> None:
        check_fields(self, "value.")
        _check(self.warmup or self.experience, "value.experience", "value.warmup and value.experience are both false: nothing to learn from")


PEER_REWARDS = ("sparse", "ttc")


@dataclass
class PeerConfig:
    """A model-free peer (stable-baselines3; `conf/peer/<algorithm>.yaml`): `train_peer` trains it
    and publishes its policy to `artifact`; plan_eval with `planner=sb3` drives with that policy.
    `seed` is the seed the policy is (train_peer: the top-level `seed`) or was trained with."""

    algorithm: str = "ppo"  # ppo | dqn | qrdqn (pipeline/peers/algorithms.py)
    env_steps: Annotated[int, POSITIVE] = 100_000  # training budget [env steps, all training envs together]
    reward: Annotated[str, one_of(*PEER_REWARDS)] = "sparse"  # sparse: the env's own (-1 at a crash); ttc: also the planner's TTC cost per step (pipeline/peers/envs.py)
    ttc_weight: Annotated[float, NON_NEGATIVE] = 0.01  # reward=ttc: reward lost per step at a capped cost
    ttc_cost_cap: Annotated[float, POSITIVE] = 10.0  # [1/s] reward=ttc: the cost at and above which a step loses ttc_weight
    cost: Optional[Dict[str, Any]] = None  # reward=ttc: the planner's cost node (conf/planner/cost/ttc.yaml)
    vehicles: Annotated[int, AT_LEAST_ONE, at_most(64)] = 6  # HDV rows in the fixed-size view (pipeline/peers/view.py)
    n_envs: Annotated[int, AT_LEAST_ONE] = 4  # training envs stepped together
    policy: Dict[str, Any] = field(default_factory=lambda: {"net_arch": [64, 64]})  # the network's shape
    hyper: Dict[str, Any] = field(default_factory=dict)  # the algorithm's own arguments, stable-baselines3's names
    curve_every_steps: Annotated[int, POSITIVE] = 2000  # [env steps] between two points of the learning curve
    curve_window: Annotated[int, POSITIVE] = 100  # [episodes] the curve's success rate is over the last this many
    seed: int = II("seed")
    artifact: str = "${paths.models_dir}/peers/${peer.algorithm}-${peer.reward}-v${speed}-steps${peer.env_steps}-seed${peer.seed}"

    def __post_init__(self) -> None:
        from pipeline.peers.algorithms import ALGORITHMS, check_arch

        _check(self.algorithm in ALGORITHMS, "peer.algorithm", f"must be one of {sorted(ALGORITHMS)}, got {self.algorithm!r}")
        check_fields(self, "peer.")
        _check(self.reward != "ttc" or self.cost is not None, "peer.cost", "reward=ttc needs the planner's cost node")
        if isinstance(self.seed, int):  # (an interpolation while the schema is registered)
            _check(self.seed >= 0, "peer.seed", f"must be >= 0, got {self.seed}")
        check_arch(self.algorithm, self.policy)


MAX_SEQUENCES = 10_000  # n: a decision's candidate array is n x h x agents x state
MAX_HORIZON = 200  # h: 10 s of look-ahead, twice the default episode
MAX_EPISODES = 1_000_000
MAX_JOBS = 256  # jobs: processes on one machine


@dataclass
class AppConfig:
    """The root config. The paper's names sit at the top; groups interpolate them."""

    speed: Annotated[float, POSITIVE] = 20.0  # [m/s] initial average speed (paper: 15, 20, 25)
    n: Annotated[int, POSITIVE, at_most(MAX_SEQUENCES, f"{MAX_SEQUENCES} (memory grows with n x h)")] = 30  # sampled action sequences per decision
    h: Annotated[int, POSITIVE, at_most(MAX_HORIZON, f"{MAX_HORIZON} steps (10 s)")] = 3  # planning horizon [steps of 0.05 s]
    episodes: Annotated[int, POSITIVE, at_most(MAX_EPISODES)] = 20  # episodes of the stage (warmup_collect: 50, plan_eval: 20)
    seed: Annotated[int, NON_NEGATIVE] = 0
    window: Annotated[int, POSITIVE, at_most(100, "100 steps (5 s of history)")] = 5  # history window of the predictors [steps] (paper: 5)
    stage: str = MISSING
    paths: PathsConfig = field(default_factory=PathsConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    predictor: PredictorConfig = field(default_factory=PredictorConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    warmup: WarmupConfig = field(default_factory=WarmupConfig)
    planner: Any = None  # a `_target_` node (conf/planner/<name>.yaml) plus its `name`; required
    record: bool = False  # plan_eval: save an animated GIF of the first episode
    jobs: Annotated[int, NON_NEGATIVE, at_most(MAX_JOBS)] = 0  # plan_eval: processes sharing the episodes (0: every core; 1 in a parallel sweep's job)
    configuration: Optional[str] = None  # the named configuration this run is (conf/configuration/<name>.yaml); reports group runs by it
    report: ReportConfig = field(default_factory=ReportConfig)
    regulatory: RegulatoryConfig = field(default_factory=RegulatoryConfig)
    retrain: RetrainConfig = field(default_factory=RetrainConfig)
    peer: PeerConfig = field(default_factory=PeerConfig)
    value: ValueConfig = field(default_factory=ValueConfig)

    def __post_init__(self) -> None:
        check_fields(self)


def register_configs() -> None:
    cs = ConfigStore.instance()
    # one root schema: its typed fields check every group option merged onto them, and no
    # internal `*_schema` entry shows up (or can be picked) as a group option
    cs.store(name="app_schema", node=AppConfig)


register_configs()


def unknown_key(dotted: str, key: str, schema, prefix: str) -> str:
    """The one-line error for `dotted`, whose part `key` (under `prefix`) `schema` does not
    declare, with a did-you-mean: the nearest key there, else the same key at the top level (a
    key given under the wrong node), else the keys there are."""
    fields = [f.name for f in dataclasses.fields(schema)]
    if nearest(key, fields) is None and prefix and key in {f.name for f in dataclasses.fields(AppConfig)}:
        return f"{dotted}: unknown key (not in the {schema.__name__} schema); did you mean `{key}`?"
    return f"{dotted}: unknown key (not in the {schema.__name__} schema){did_you_mean(key, fields, prefix)}"


def _unknown_keys(node: DictConfig, prefix: str = "") -> None:
    """Refuse keys of a schema-typed node that its dataclass does not declare."""
    schema = OmegaConf.get_type(node)
    if schema is None or not dataclasses.is_dataclass(schema):
        return
    fields = [f.name for f in dataclasses.fields(schema)]
    for key in node.keys():
        dotted = f"{prefix}{key}"
        if key not in fields:
            raise ConfigError(unknown_key(dotted, str(key), schema, prefix))
        child = node._get_node(key)
        if isinstance(child, DictConfig) and not child._is_missing() and not child._is_none():
            _unknown_keys(child, f"{dotted}.")


def unknown_override(arguments: list[str]) -> str | None:
    """The first command-line override (`key=value`, no `+`) whose key the schema does not
    declare, as the one-line error `validate` gives (with a did-you-mean), so that it comes
    before Hydra's own advice to append the key with `+`; None if every key is known. Keys under
    an untyped node (the planner's) and config groups, nested ones too (`planner/dynamics=...`,
    `planner/cost/terms@planner.cost.terms.x=...`), are left to Hydra."""
    import typing

    groups = {p.name for p in (REPO_ROOT / "conf").iterdir() if p.is_dir()}
    for arg in arguments:
        if arg.startswith(("-", "+", "~")) or "=" not in arg:
            continue
        key = arg.split("=", 1)[0]
        if key.startswith("hydra") or key.split("@")[0].split("/")[0] in groups:
            continue
        schema, done = AppConfig, []
        for part in key.split("."):
            hints = typing.get_type_hints(schema)
            if part not in {f.name for f in dataclasses.fields(schema)}:
                return unknown_key(key, part, schema, ".".join(done + [""]) if done else "")
            done.append(part)
            schema = typing.get_args(hints[part])[0] if typing.get_origin(hints[part]) is Annotated else hints[part]
            if not dataclasses.is_dataclass(schema):
                break
    return None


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
    _anchor_paths(cfg)
    try:
        OmegaConf.resolve(cfg)
        check_numbers(AppConfig, cfg)  # the keys given, before the groups that copy them (`episodes`, not `retrain.eval_episodes`)
        obj = OmegaConf.to_object(cfg)
    except ConfigError:
        raise
    except OmegaConfBaseException as e:  # wrong type, missing value, unknown key
        if isinstance(e.__context__, ConfigError):  # raised by a resolver of ours, naming its key
            raise e.__context__ from None
        key = getattr(e, "full_key", None) or "config"
        message = getattr(e, "msg", None) or str(e).splitlines()[0]
        raise ConfigError(f"{key}: {message}") from None
    except ValueError as e:  # a __post_init__ check raised without the group prefix
        raise ConfigError(str(e)) from None
    if not isinstance(obj, AppConfig):
        raise ConfigError("the config root is not an AppConfig (missing `app_schema` in defaults?)")
    _non_finite(obj, "")
    _check_components(obj)
    _check_labels(obj)
    if obj.peer.cost is not None:
        from pipeline import components

        components.check(obj.peer.cost, "peer.cost")
    return obj


def compose_in_process(config_name: str, overrides: list[str]) -> AppConfig:
    """The validated config of a stage (`conf/<config_name>.yaml` with `overrides`), composed in
    this process as a benchmark needs it: tracking off and a temporary run folder, removed
    again, since no run is started there."""
    import tempfile

    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(REPO_ROOT / "conf"), version_base="1.3"), tempfile.TemporaryDirectory() as run_dir:
        return validate(compose(config_name, [*overrides, "tracking.enabled=false", f"paths.run_dir={run_dir}"]))


PATH_KEYS = (*(f"paths.{f.name}" for f in dataclasses.fields(PathsConfig)), "predictor.artifact", "retrain.artifact")


def _anchor_paths(cfg: DictConfig) -> None:
    """A relative location (a path key, or a model folder) is taken from the repo root, as
    `PathsConfig` says, wherever the command runs; the keys that interpolate it follow."""
    for key in PATH_KEYS:
        try:
            value = OmegaConf.select(cfg, key, throw_on_missing=False)
        except OmegaConfBaseException:
            continue  # reported by validate with its key
        if isinstance(value, str) and value and not os.path.isabs(value):
            OmegaConf.update(cfg, key, os.path.normpath(REPO_ROOT / value), merge=False)


def _check_labels(app: AppConfig) -> None:
    """The keys a run is labelled by (its name, params, file names: `speed`, `n`, `h`) are the
    values it runs with: a group key set apart from them is refused, naming both."""
    _check(app.scenario.speed == app.speed, "scenario.speed",
           f"is {app.scenario.speed:g} but speed={app.speed:g} labels the run; set speed={app.scenario.speed:g} instead")  # fmt: skip
    optimizer = app.planner.get("optimizer") if isinstance(app.planner, dict) else None
    if isinstance(optimizer, dict):
        for key, top in (("n", app.n), ("horizon", app.h)):
            value, name = optimizer.get(key), "n" if key == "n" else "h"
            _check(value is None or value == top, f"planner.optimizer.{key}",
                   f"is {value} but {name}={top} labels the run; set {name}={value} instead")  # fmt: skip


def _check_components(app: AppConfig) -> None:
    """The planner and the predictor's network are `_target_` nodes: each is checked against
    its target's signature (keys, required arguments, types, ranges), naming the dotted key."""
    from pipeline import components

    planner = app.planner
    if not isinstance(planner, dict):
        raise ConfigError(f"planner: must be a planner node (conf/planner/<name>.yaml), got {planner!r}")
    name = planner.get("name")
    _check(isinstance(name, str) and bool(_NAME.fullmatch(name)), "planner.name", f"must be a plain name ([A-Za-z0-9_.-]), got {name!r}")
    components.check({k: v for k, v in planner.items() if k != "name"}, "planner")
    if app.predictor.net is None:
        raise ConfigError("predictor.net: missing (the network's `_target_` node, see conf/predictor/)")
    components.check(app.predictor.net, "predictor.net")
    if app.predictor.probabilistic and not components.wants(app.predictor.net, "out_features"):
        raise ConfigError(
            f"predictor.probabilistic: {app.predictor.net[components.TARGET]} takes no `out_features` argument, "
            "so its members cannot have a Gaussian head (mean and log-variance)"
        )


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
    for key in ("paths", "tracking", "report", "regulatory", "record", "configuration", "jobs"):
        values.pop(key, None)
    values["predictor"].pop("artifact", None)
    if app.predictor.base is None:  # a plain predictor records as before ensembles existed
        for key in ("base", "members", "probabilistic"):
            values["predictor"].pop(key)
    values["retrain"].pop("artifact", None)
    for name in grid_families():  # a grid shapes only its own runs' data
        if name != app.scenario.family:
            values["scenario"].pop(name, None)
    values.pop("value", None)  # nor does the value's training (a planner using it records its node in `planner`)
    values.pop("peer", None)  # a model-free peer shapes no buffer (a planner=sb3 run records its policy in `planner`)
    return {**values, "stage": stage}
