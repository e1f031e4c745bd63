"""The registry of scenario families: the one list of them.

Each family is one module here: a `FamilyParams` dataclass (its own keys, `scenario.<name>.*`)
and a builder placing its vehicles, registered with `register_family`. The config schema
(`pipeline.sim.config.ScenarioConfig` gets one field per family), `mixed` (draws a registered
family per episode), the warm-up defaults, the calibration benchmark and the family contract
tests all read `FAMILIES`. Adding a family: a module that calls `register_family`, its import
below, and `conf/scenario/<name>.yaml` (see README, "Extending").

Registration order is the order `mixed` draws from (`rng.choice` over the names): a new
family goes last, or every `mixed` episode of a seed changes.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.families.base import FAMILY_ROLES, Builder, Family, FamilyParams, Scene

MIXED = "mixed"
"""Not a family: draws one of the registered families per episode."""

FAMILIES: dict[str, Family] = {}
"""name -> Family, in registration order."""


def register_family(params: type[FamilyParams], build: Builder) -> Family:
    """Register `params.FAMILY` with its parameter dataclass and builder. Called by the family
    modules imported below: `ScenarioConfig` gets its family fields when `pipeline.sim.config`
    is first imported, so a family registered later has no config node."""
    name = params.FAMILY
    if not name.isidentifier() or name == MIXED:
        raise ValueError(f"a family name must be an identifier other than {MIXED!r}, got {name!r}")
    if name in FAMILIES:
        raise ValueError(f"scenario family {name!r} is registered twice")
    FAMILIES[name] = Family(name, params, build)
    return FAMILIES[name]


def family_choices() -> tuple[str, ...]:
    """Every valid `scenario.family`: the registered families, then `mixed`."""
    return (*FAMILIES, MIXED)


def draw_family(family: str, rng: np.random.Generator) -> str:
    """The family of an episode: `family` itself, or for `mixed` one registered family drawn
    uniformly from `rng` (one `rng.choice` call)."""
    return family if family != MIXED else str(rng.choice(tuple(FAMILIES)))


# the families, in the order `mixed` draws from (append new ones at the end)
from pipeline.sim.families import side  # noqa: E402,F401  (side_left, side_right)
from pipeline.sim.families import cut_in  # noqa: E402,F401

__all__ = [
    "FAMILIES",
    "FAMILY_ROLES",
    "MIXED",
    "Builder",
    "Family",
    "FamilyParams",
    "Scene",
    "draw_family",
    "family_choices",
    "register_family",
]
