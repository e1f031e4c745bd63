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
