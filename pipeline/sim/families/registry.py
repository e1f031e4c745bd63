"""The registry itself (the family modules import it; `pipeline.sim.families` imports them)."""

from __future__ import annotations

import numpy as np

from pipeline.sim.families.base import Builder, Family, FamilyParams

MIXED = "mixed"
"""Not a family: draws one of the registered families per episode."""

FAMILIES: dict[str, Family] = {}
"""name -> Family, in registration order."""


def register_family(params: type[FamilyParams], build: Builder) -> Family:
    """Register `params.FAMILY` with its parameter dataclass and builder. Called by the family
    modules imported by `pipeline.sim.families`: `ScenarioConfig` gets its family fields when `pipeline.sim.config`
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
