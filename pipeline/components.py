"""Components built from `_target_` config nodes with `hydra.utils.instantiate`.

A node names a class (or function) by its import path and gives its arguments by the code's
own names, e.g. `conf/planner/optimizer/cem.yaml`:

    _target_: pipeline.planning.optimizers.CEM
    n: ${n}
    horizon: ${h}
    iterations: 3
    ...

The target's signature is the node's schema: `check` refuses a key it does not take (with a
did-you-mean), a required argument the node does not give, a value of the wrong type, and a
value outside the range its annotation declares (`pipeline.checks`: `n: PositiveInt`), each
naming the dotted key, before any work starts. Arguments that only exist at run time (a
generator, loaded models, the scenario) are never written in YAML: `build` injects them by name
from `provide` (name -> zero-argument callable, called only when some target asks for the
name), so models are loaded only by planners whose components take them. Nodes nested in a
node are built first (depth first), and so is a mapping of nodes (the objective's `terms`:
name -> node), built into a dict of the same names.

Importing this module imports neither torch nor highway-env; `check` and `build` import the
targets they are given.
"""

from __future__ import annotations

import inspect
import typing
from collections.abc import Callable, Mapping
from typing import Any

from pipeline.checks import check_arguments
from pipeline.errors import ConfigError, did_you_mean

TARGET = "_target_"
RUNTIME = ("rng", "window", "scenario", "f_cav", "f_hdv", "in_features", "out_features")
"""Argument names that are supplied at run time, never from a config file."""


def is_component(value: Any) -> bool:
    return isinstance(value, Mapping) and TARGET in value


def is_component_map(value: Any) -> bool:
    """A mapping of names to component nodes (and nothing else), e.g. the objective's `terms`."""
    return isinstance(value, Mapping) and bool(value) and TARGET not in value and all(is_component(v) for v in value.values())


def target_of(node: Mapping, key: str) -> Callable:
    from hydra.utils import get_object

    path = node.get(TARGET)
    if not isinstance(path, str) or not path:
        raise ConfigError(f"{key}.{TARGET}: must name a class by its import path, got {path!r}")
    try:
        return get_object(path)
    except Exception as e:  # noqa: BLE001 - an import error, a missing attribute...
        raise ConfigError(f"{key}.{TARGET}: cannot import {path!r} ({str(e).splitlines()[0]})") from None


def _signature(target: Callable) -> tuple[dict[str, inspect.Parameter], dict[str, Any]]:
    sig = inspect.signature(target)
    params = {n: p for n, p in sig.parameters.items() if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)}
    try:
        hints = typing.get_type_hints(target.__init__ if inspect.isclass(target) else target)
    except Exception:  # noqa: BLE001 - unresolvable annotations: skip the type checks
        hints = {}
    return params, hints


_SCALARS = {int: (int,), float: (int, float), bool: (bool,), str: (str,)}


def _check_type(value: Any, hint: Any, key: str) -> None:
    accepted = _SCALARS.get(hint)
    if accepted is None:
        return
    if isinstance(value, bool) and hint is not bool:
        raise ConfigError(f"{key}: must be {'an' if hint is int else 'a'} {hint.__name__}, got {value!r}")
    if not isinstance(value, accepted):
        raise ConfigError(f"{key}: must be {'an' if hint is int else 'a'} {hint.__name__}, got {value!r}")


def check(node: Mapping, key: str, *, provided: tuple[str, ...] = RUNTIME) -> None:
    """Refuse a node whose keys, required arguments, types or ranges do not fit its target."""
    if not is_component(node):
        raise ConfigError(f"{key}: must be a component node with a `{TARGET}` key, got {node!r}")
    target = target_of(node, key)
    params, hints = _signature(target)
    name = node[TARGET]
    for k, value in node.items():
        if k == TARGET:
            continue
        if k not in params or k in provided:
            why = "supplied at run time, not by the config" if k in provided else f"not an argument of {name}"
            near = did_you_mean(k, [p for p in params if p not in provided], f"{key}.")
            raise ConfigError(f"{key}.{k}: unknown key ({why}){near}")
        if is_component(value):
            check(value, f"{key}.{k}", provided=provided)
        elif is_component_map(value):
            for name_k, child in value.items():
                check(child, f"{key}.{k}.{name_k}", provided=provided)
        elif k in hints:
            _check_type(value, hints[k], f"{key}.{k}")
    for p_name, p in params.items():
        if p.default is inspect.Parameter.empty and p_name not in node and p_name not in provided:
            raise ConfigError(f"{key}.{p_name}: missing (a required argument of {name})")
    check_arguments(target, {k: v for k, v in node.items() if k != TARGET and not is_component(v) and not is_component_map(v)}, key)


def build(node: Mapping, key: str, provide: Mapping[str, Callable[[], Any]] | None = None) -> Any:
    """Instantiate `node` (nested nodes first), injecting the run-time arguments its target
    takes from `provide`."""
    from hydra.utils import instantiate

    provide = provide or {}
    target = target_of(node, key)
    params, _ = _signature(target)
    kwargs = {k: build(v, f"{key}.{k}", provide) for k, v in node.items() if is_component(v)}
    for k, v in node.items():
        if is_component_map(v):
            kwargs[k] = {name: build(child, f"{key}.{k}.{name}", provide) for name, child in v.items()}
    for p_name in params:
        if p_name in provide and p_name not in node:
            kwargs[p_name] = provide[p_name]()
    plain = {k: v for k, v in node.items() if k not in kwargs}
    # built objects go to the call, not through instantiate: OmegaConf would turn a dataclass
    # instance back into a config node
    return instantiate(plain, _partial_=True, _recursive_=False, _convert_="all")(**kwargs)


def wants(node: Any, name: str) -> bool:
    """Whether building `node` would ask for the run-time argument `name` (e.g. `f_cav`:
    this planner needs the predictors)."""
    if not is_component(node):
        return False
    params, _ = _signature(target_of(node, "node"))
    children = [c for v in node.values() for c in (v.values() if is_component_map(v) else [v])]
    return (name in params and name not in node) or any(wants(c, name) for c in children)


def flatten(node: Mapping, prefix: str) -> dict[str, Any]:
    """{dotted key: leaf value} of a node, for tracking as parameters."""
    out: dict[str, Any] = {}
    for k, v in node.items():
        if isinstance(v, Mapping):
            out.update(flatten(v, f"{prefix}.{k}"))
        else:
            out[f"{prefix}.{k}"] = v
    return out
