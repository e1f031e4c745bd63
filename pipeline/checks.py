"""The one way values are range-checked: `Rule`s declared beside the value's type.

A rule says what a value must be (`POSITIVE`, `FRACTION`, `at_least(5.0, "one vehicle length")`,
`one_of("mean", "max")`); it is declared where the value is declared, in the type:

    def __init__(self, n: PositiveInt, alpha: Annotated[float, FRACTION_BELOW_ONE], rng): ...

    @dataclass
    class ScenarioConfig:
        duration: Annotated[float, POSITIVE] = 5.0  # [s]

and checked by one mechanism: `check_arguments` for a component's signature (run by
`pipeline.components.check` on a config node, and by `@checked` when a class is built directly)
and `check_fields` for a config dataclass (called from its `__post_init__`). A value may be a
range `[low, high]` where the type says `Ranged` (drawn per episode): both ends must pass and
low <= high. Every failure raises `pipeline.errors.ConfigError("<key>: must <rule>, got <value>")`.
A rule passes only real, finite numbers (booleans are not numbers), choices excepted.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Annotated, Any

from pipeline.errors import ConfigError


@dataclass(frozen=True)
class Rule:
    test: Callable[[Any], bool]
    text: str  # completes "must ..."
    numeric: bool = True  # the value must be a finite real number first

    def passes(self, value: Any) -> bool:
        if self.numeric and not is_number(value):
            return False
        return bool(self.test(value))

    def check(self, key: str, value: Any) -> None:
        if not self.passes(value):
            raise ConfigError(f"{key}: must {self.text}, got {value!r}")


def is_number(value: Any) -> bool:
    """A finite real number (an int or a float, not a bool)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


FINITE = Rule(lambda v: True, "be a finite number")
POSITIVE = Rule(lambda v: v > 0, "be positive")
NON_NEGATIVE = Rule(lambda v: v >= 0, "be >= 0")
AT_LEAST_ONE = Rule(lambda v: v >= 1, "be >= 1")
FRACTION = Rule(lambda v: 0 <= v <= 1, "lie in [0, 1]")
FRACTION_BELOW_ONE = Rule(lambda v: 0 <= v < 1, "lie in [0, 1)")
FRACTION_ABOVE_ZERO = Rule(lambda v: 0 < v <= 1, "lie in (0, 1]")
OPEN_FRACTION = Rule(lambda v: 0 < v < 1, "lie in (0, 1)")
INTEGER = Rule(lambda v: int(v) == v, "be an integer")


def at_least(low: float, why: str | None = None) -> Rule:
    return Rule(lambda v: v >= low, f"be at least {why or low}")


def at_most(high: float, why: str | None = None) -> Rule:
    return Rule(lambda v: v <= high, f"be at most {why or high}")


def within(low: float, high: float, unit: str = "") -> Rule:
    """low <= value <= high (a plausibility bound, `unit` for the message)."""
    return Rule(lambda v: low <= v <= high, f"lie in [{low:g}, {high:g}]{' ' + unit if unit else ''}")


def one_of(*choices: Any) -> Rule:
    return Rule(lambda v: v in choices, f"be one of {choices}", numeric=False)


# the declared types most components need
PositiveInt = Annotated[int, POSITIVE]
PositiveFloat = Annotated[float, POSITIVE]
NonNegativeInt = Annotated[int, NON_NEGATIVE]
NonNegativeFloat = Annotated[float, NON_NEGATIVE]


def is_range(value: Any) -> bool:
    """A `[low, high]` range (a list or tuple), as opposed to a fixed value."""
    return isinstance(value, (list, tuple))


def check_value(key: str, value: Any, rules: tuple[Rule, ...], ranged: bool = False) -> None:
    """`value` against each rule; with `ranged`, a range `[low, high]` is checked end by end
    and must have low <= high."""
    if ranged and is_range(value):
        if len(value) != 2:
            raise ConfigError(f"{key}: must be a number or a range [low, high], got {list(value)!r}")
        for end in value:
            check_value(key, end, rules)
        if value[0] > value[1]:
            raise ConfigError(f"{key}: must be a range [low, high] with low <= high, got {list(value)!r}")
        return
    for rule in rules:
        rule.check(key, value)


RANGED = object()
"""Marker in an `Annotated` type: the value may be a range `[low, high]` (see `Ranged`)."""


def rules_of(hint: Any) -> tuple[tuple[Rule, ...], bool]:
    """The rules declared in a type hint (`Annotated[float, POSITIVE]`) and whether it may be a range."""
    if typing.get_origin(hint) is not Annotated:
        return (), False
    extras = hint.__metadata__
    return tuple(e for e in extras if isinstance(e, Rule)), any(e is RANGED for e in extras)


def hints_of(target: Callable) -> dict[str, Any]:
    """Type hints of a function or of a class's `__init__`, with their `Annotated` rules."""
    fn = target.__init__ if inspect.isclass(target) else target
    try:
        return typing.get_type_hints(fn, include_extras=True)
    except Exception:  # noqa: BLE001 - unresolvable annotations: nothing to check
        return {}


def check_arguments(target: Callable, values: Mapping[str, Any], prefix: str = "") -> None:
    """Each of `values` (argument name -> value) against the rules its annotation in `target`'s
    signature declares; errors name `<prefix>.<argument>`."""
    hints = hints_of(target)
    for name, value in values.items():
        rules, ranged = rules_of(hints.get(name))
        if rules or ranged:
            check_value(f"{prefix}.{name}" if prefix else name, value, rules, ranged)


@functools.lru_cache(maxsize=None)
def _field_rules(cls: type) -> tuple[tuple[str, tuple[Rule, ...], bool], ...]:
    hints = typing.get_type_hints(cls, include_extras=True)
    declared = ((f.name, *rules_of(hints.get(f.name))) for f in dataclasses.fields(cls))
    return tuple(d for d in declared if d[1] or d[2])


def check_fields(obj: Any, prefix: str = "") -> None:
    """Each field of the dataclass `obj` against the rules its annotation declares; errors name
    `<prefix><field>` (`prefix` ends with a dot when given)."""
    for name, rules, ranged in _field_rules(type(obj)):
        check_value(f"{prefix}{name}", getattr(obj, name), rules, ranged)


def check_numbers(cls: type, values: Any, prefix: str = "") -> None:
    """The numbers among `values` (a mapping of `cls`'s field names, e.g. a config node not yet
    built into `cls`) against the rules `cls` declares for them; other values are left to the
    type checks that building `cls` makes."""
    for name, rules, ranged in _field_rules(cls):
        value = values.get(name)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            check_value(f"{prefix}{name}", value, rules, ranged)


def checked(cls: type) -> type:
    """Class decorator: its constructor checks its arguments' declared rules (as a config node
    of it would be checked), so a component built directly refuses what a config would."""
    init = cls.__init__
    signature = inspect.signature(init)

    @functools.wraps(init)
    def __init__(self, *args, **kwargs):
        bound = signature.bind(self, *args, **kwargs)
        check_arguments(cls, {k: v for k, v in bound.arguments.items() if k != "self"})
        init(self, *args, **kwargs)

    cls.__init__ = __init__
    return cls
