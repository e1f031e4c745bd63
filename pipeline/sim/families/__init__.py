"""The registry of scenario families: the one list of them.

Each family is one module here: a `FamilyParams` dataclass (its own keys, `scenario.<name>.*`)
and a builder placing its vehicles, registered with `register_family`. The config schema
(`pipeline.sim.config.ScenarioConfig` gets one field per family), `mixed` (draws a registered
family per episode), the warm-up defaults, the calibration benchmark and the family contract
tests all read `FAMILIES`. Adding a family: a module that calls `register_family`, its import
below (the module imports `register_family` from `pipeline.sim.families.registry`), and `conf/scenario/<name>.yaml` (see README, "Extending").

Registration order is the order `mixed` draws from (`rng.choice` over the names): a new
family goes last, or every `mixed` episode of a seed changes.
"""

from __future__ import annotations

from pipeline.sim.families.base import FAMILY_ROLES, Builder, Family, FamilyParams, FixedScene, Scene
from pipeline.sim.families.registry import (
    FAMILIES,
    GRID,
    MIXED,
    STOCHASTIC,
    draw_family,
    family_choices,
    grid_families,
    register_family,
    stochastic_families,
)

# the families, in the order `mixed` draws from (append new ones at the end)
from pipeline.sim.families import side  # noqa: E402,F401  (side_left, side_right)
from pipeline.sim.families import cut_in  # noqa: E402,F401
from pipeline.sim.families import lead_brake  # noqa: E402,F401
from pipeline.sim.families import drift  # noqa: E402,F401
from pipeline.sim.families import double  # noqa: E402,F401

# the deterministic grids (never drawn by `mixed`): UN R157 ALKS and Euro NCAP CCRb test catalogues
from pipeline.sim.families import r157  # noqa: E402,F401  (r157_cut_in, r157_cut_out, r157_lead_brake)
from pipeline.sim.families import ncap  # noqa: E402,F401  (ncap_ccrb)

__all__ = [
    "FAMILIES",
    "FAMILY_ROLES",
    "MIXED",
    "Builder",
    "Family",
    "FamilyParams",
    "FixedScene",
    "GRID",
    "STOCHASTIC",
    "Scene",
    "draw_family",
    "family_choices",
    "grid_families",
    "register_family",
    "stochastic_families",
]
