"""The simulator side: the crash-imminent scenario as a gymnasium environment.

Names are imported on first use (PEP 562), so `import pipeline.sim.config` or
`pipeline.config` does not load highway-env.
"""

from __future__ import annotations

import importlib

ENV_ID = "CrashImminent-v0"

_LAZY = {
    "KEEP": "pipeline.sim.actions",
    "N_ACTIONS": "pipeline.sim.actions",
    "ControlState": "pipeline.sim.actions",
    "apply_action": "pipeline.sim.actions",
    "ConfigError": "pipeline.errors",
    "FAMILIES": "pipeline.sim.families",
    "MIXED": "pipeline.sim.families",
    "register_family": "pipeline.sim.families",
    "ScenarioConfig": "pipeline.sim.config",
    "CONTROL_FEATURES": "pipeline.sim.features",
    "OBS_FEATURES": "pipeline.sim.features",
    "STATE_FEATURES": "pipeline.sim.features",
    "DT_S": "pipeline.sim.env",
    "CrashImminentEnv": "pipeline.sim.env",
    "ROLES": "pipeline.sim.vehicles",
    "TRAFFIC": "pipeline.sim.vehicles",
}

__all__ = ["ENV_ID", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'pipeline.sim' has no attribute {name!r}")
