"""Range rules for the `check_params(params)` hooks of planning components (see
`pipeline.components.check`): `require(params, RULE, *names)` raises
`ValueError("<name>: must <rule>, got <value>")` for the first named parameter present in
`params` that breaks the rule (NaN breaks every rule)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Rule:
    test: Callable[[float], bool]
    text: str  # completes "must ..."


POSITIVE = Rule(lambda v: v > 0, "be positive")
NON_NEGATIVE = Rule(lambda v: v >= 0, "be >= 0")
AT_LEAST_ONE = Rule(lambda v: v >= 1, "be >= 1")
FRACTION_BELOW_ONE = Rule(lambda v: 0 <= v < 1, "lie in [0, 1)")
FRACTION_ABOVE_ZERO = Rule(lambda v: 0 < v <= 1, "lie in (0, 1]")


def require(params: dict, rule: Rule, *names: str) -> None:
    for name in names:
        if name in params and not rule.test(params[name]):
            raise ValueError(f"{name}: must {rule.text}, got {params[name]}")
