"""Range checks of scenario parameters: each raises `ConfigError` naming the key it was given."""

from __future__ import annotations

import math

from pipeline.errors import ConfigError


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def finite(name: str, value: float) -> None:
    if not _number(value):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")


def positive(name: str, value: float) -> None:
    if not (_number(value) and value > 0):
        raise ConfigError(f"{name} must be a positive number, got {value!r}")


def non_negative(name: str, value: float) -> None:
    if not (_number(value) and value >= 0):
        raise ConfigError(f"{name} must be a non-negative number, got {value!r}")


def fraction(name: str, value: float) -> None:
    if not (_number(value) and 0 <= value <= 1):
        raise ConfigError(f"{name} must lie in [0, 1], got {value!r}")


def at_least(name: str, value: float, low: float, why: str) -> None:
    if not (_number(value) and value >= low):
        raise ConfigError(f"{name} must be at least {why}, got {value!r}")


def is_range(value) -> bool:
    """A `[low, high]` range (a list or tuple), as opposed to a fixed value."""
    return isinstance(value, (list, tuple))


def ranged(check, name: str, value, *args) -> None:
    """Check a value that may be fixed or a range `[low, high]` drawn per episode: each end
    passes `check(name, end, *args)` and `low <= high`; the error names the key."""
    if not is_range(value):
        check(name, value, *args)
        return
    if len(value) != 2:
        raise ConfigError(f"{name} must be a number or a range [low, high], got {list(value)!r}")
    low, high = value
    check(name, low, *args)
    check(name, high, *args)
    if low > high:
        raise ConfigError(f"{name} must be a range [low, high] with low <= high, got {list(value)!r}")


def draw(value, rng) -> float:
    """One episode's value of a fixed value or a range `[low, high]`: always exactly one
    `rng.uniform` call (a fixed value v is `uniform(v, v) == v`), so fixing a parameter to the
    value an episode drew replays that episode, every later draw included."""
    low, high = value if is_range(value) else (value, value)
    return float(rng.uniform(low, high))
