"""The registry itself (the family modules import it; `pipeline.sim.families` imports them)."""

from __future__ import annotations

import numpy as np

from pipeline.sim.families.base import Builder, Family, FamilyParams

MIXED = "mixed"
"""Not a family: draws one of the registered stochastic families per episode."""

STOCHASTIC, GRID = "stochastic", "grid"
KINDS = (STOCHASTIC, GRID)
"""The two kinds of family, by their parameter class's `KIND`: a stochastic family draws its
parameters per episode (`mixed` draws among these, the warm-up cycles through them, the
calibration benchmark calibrates them); a grid family is a deterministic parameter grid whose
episodes are its cells, each a stable scenario id (`pipeline.sim.families.grid`)."""

FAMILIES: dict[str, Family] = {}
"""name -> Family, in registration order (both kinds)."""


def register_family(params: type[FamilyParams], build: Builder) -> Family:
    """Register `params.FAMILY` with its parameter dataclass and builder. Called by the family
    modules imported by `pipeline.sim.families`: `ScenarioConfig` gets its family fields when `pipeline.sim.config`
    is first imported, so a family registered later has no config node."""
    name = params.FAMILY
    if params.KIND not in KINDS:
        raise ValueError(f"family {name!r}: KIND must be one of {KINDS}, got {params.KIND!r}")
    if not name.isidentifier() or name == MIXED:
        raise ValueError(f"a family name must be an identifier other than {MIXED!r}, got {name!r}")
    if name in FAMILIES:
        raise ValueError(f"scenario family {name!r} is registered twice")
    FAMILIES[name] = Family(name, params, build)
    return FAMILIES[name]


def stochastic_families() -> tuple[str, ...]:
    """The stochastic families, in registration order: what `mixed` draws from and what the
    warm-up cycles through."""
    return tuple(name for name, family in FAMILIES.items() if family.params.KIND == STOCHASTIC)


def grid_families() -> tuple[str, ...]:
    """The deterministic grid families, in registration order."""
    return tuple(name for name, family in FAMILIES.items() if family.params.KIND == GRID)


def family_choices() -> tuple[str, ...]:
    """Every valid `scenario.family`: the registered families, then `mixed`."""
    return (*FAMILIES, MIXED)


def draw_family(family: str, rng: np.random.Generator) -> str:
    """The family of an episode: `family` itself, or for `mixed` one stochastic family drawn
    uniformly from `rng` (one `rng.choice` call)."""
    return family if family != MIXED else str(rng.choice(stochastic_families()))
