"""The algorithms a model-free peer can be, by name, and checks of their config.

`peer.algorithm` picks one of `ALGORITHMS`; `peer.hyper` holds its own constructor arguments by
stable-baselines3's names (`learning_rate`, `n_steps`, ...), checked against its signature;
`peer.policy` holds the network's shape (`ARCH_KEYS`: what a saved policy records and is
rebuilt from). Only scalars are accepted there: a config or a manifest never names code.
stable-baselines3 and sb3-contrib are imported on first use.
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass

from pipeline.checks import AT_LEAST_ONE, FRACTION, FRACTION_ABOVE_ZERO, INTEGER, NON_NEGATIVE, POSITIVE, Rule, check_value
from pipeline.errors import ConfigError, did_you_mean

NOT_CONFIGURABLE = ("self", "policy", "env", "policy_kwargs", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model",
                    "rollout_buffer_class", "rollout_buffer_kwargs", "replay_buffer_class", "replay_buffer_kwargs")  # fmt: skip
"""Constructor arguments set by the training code (or objects): not in `peer.hyper`."""
MAX_LAYER_WIDTH = 4096
MAX_LAYERS = 8


@dataclass(frozen=True)
class Algorithm:
    module: str  # where the class lives (stable_baselines3 or sb3_contrib)
    name: str  # the class
    arch_keys: tuple[str, ...]  # `peer.policy` keys: the network's shape

    def load(self) -> type:
        return getattr(importlib.import_module(self.module), self.name)

    def policy_class(self) -> type:
        """The MLP policy class the algorithm trains (its `MlpPolicy`)."""
        return self.load().policy_aliases["MlpPolicy"]


ALGORITHMS = {
    "ppo": Algorithm("stable_baselines3", "PPO", ("net_arch",)),
    "dqn": Algorithm("stable_baselines3", "DQN", ("net_arch",)),
    "qrdqn": Algorithm("sb3_contrib", "QRDQN", ("net_arch", "n_quantiles")),
}


def algorithm_of(name: str, key: str = "peer.algorithm") -> Algorithm:
    if name not in ALGORITHMS:
        raise ConfigError(f"{key}: must be one of {sorted(ALGORITHMS)}, got {name!r}")
    return ALGORITHMS[name]


def _is_scalar(value) -> bool:
    return isinstance(value, (int, float, str, bool))


HYPER_RULES = {  # the numeric arguments of stable-baselines3's DQN / PPO / QR-DQN, checked before any training
    "learning_rate": (POSITIVE,),
    "gamma": (FRACTION,),
    "gae_lambda": (FRACTION,),
    "clip_range": (POSITIVE,),
    "ent_coef": (NON_NEGATIVE,),
    "vf_coef": (NON_NEGATIVE,),
    "max_grad_norm": (POSITIVE,),
    "tau": (FRACTION_ABOVE_ZERO,),
    "exploration_fraction": (FRACTION,),
    "exploration_initial_eps": (FRACTION,),
    "exploration_final_eps": (FRACTION,),
    "n_steps": (INTEGER, AT_LEAST_ONE),  # PPO: rollout steps per env; DQN: n-step returns
    "batch_size": (INTEGER, AT_LEAST_ONE),
    "n_epochs": (INTEGER, AT_LEAST_ONE),
    "buffer_size": (INTEGER, AT_LEAST_ONE),
    "learning_starts": (INTEGER, NON_NEGATIVE),
    "train_freq": (INTEGER, AT_LEAST_ONE),
    "gradient_steps": (INTEGER, Rule(lambda v: v == -1 or v >= 1, "be -1 (as many as env steps) or >= 1")),
    "target_update_interval": (INTEGER, AT_LEAST_ONE),
}


def check_hyper(algorithm: str, hyper: dict, key: str = "peer.hyper") -> None:
    """Each key must be a configurable argument of the algorithm, each value a scalar; the numeric
    arguments of `HYPER_RULES` a number in their range."""
    params = [p for p in inspect.signature(algorithm_of(algorithm).load().__init__).parameters if p not in NOT_CONFIGURABLE]
    for name, value in hyper.items():
        if name not in params:
            raise ConfigError(f"{key}.{name}: unknown key (not an argument of {ALGORITHMS[algorithm].name}){did_you_mean(name, params, f'{key}.')}")
        if not _is_scalar(value):
            raise ConfigError(f"{key}.{name}: must be a number, a string or true/false, got {value!r}")
        if name in HYPER_RULES:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{key}.{name}: must be a number, got {value!r}")
            check_value(f"{key}.{name}", value, HYPER_RULES[name])


def check_arch(algorithm: str, arch: dict, key: str = "peer.policy") -> dict:
    """The network's shape: `net_arch` a list of 1 to MAX_LAYERS positive widths, plus
    `n_quantiles` for QR-DQN. Returns it as plain values (what the manifest records)."""
    allowed = algorithm_of(algorithm).arch_keys
    unknown = sorted(set(arch) - set(allowed))
    if unknown:
        raise ConfigError(f"{key}.{unknown[0]}: unknown key for {algorithm} (valid keys: {list(allowed)})")
    missing = [k for k in allowed if k not in arch]
    if missing:
        raise ConfigError(f"{key}.{missing[0]}: missing (the network of {algorithm} needs {list(allowed)})")
    layers = arch["net_arch"]
    ok = isinstance(layers, (list, tuple)) and 1 <= len(layers) <= MAX_LAYERS
    ok = ok and all(isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= MAX_LAYER_WIDTH for w in layers)
    if not ok:
        raise ConfigError(f"{key}.net_arch: must be a list of 1 to {MAX_LAYERS} layer widths in [1, {MAX_LAYER_WIDTH}], got {layers!r}")
    out = {"net_arch": [int(w) for w in layers]}
    if "n_quantiles" in allowed:
        q = arch["n_quantiles"]
        if not (isinstance(q, int) and not isinstance(q, bool) and 1 <= q <= 1000):
            raise ConfigError(f"{key}.n_quantiles: must be an integer in [1, 1000], got {q!r}")
        out["n_quantiles"] = int(q)
    return out
