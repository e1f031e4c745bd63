"""The simulator side: the crash-imminent scenario as a gymnasium environment."""

from pipeline.sim.actions import KEEP, N_ACTIONS, ControlState, apply_action
from pipeline.errors import ConfigError
from pipeline.sim.config import ScenarioConfig
from pipeline.sim.families import FAMILIES, MIXED, register_family
from pipeline.sim.env import CONTROL_FEATURES, DT_S, OBS_FEATURES, STATE_FEATURES, CrashImminentEnv
from pipeline.sim.vehicles import ROLES

ENV_ID = "CrashImminent-v0"

__all__ = [
    "CONTROL_FEATURES",
    "DT_S",
    "ENV_ID",
    "FAMILIES",
    "KEEP",
    "MIXED",
    "N_ACTIONS",
    "OBS_FEATURES",
    "ROLES",
    "STATE_FEATURES",
    "ConfigError",
    "ControlState",
    "CrashImminentEnv",
    "ScenarioConfig",
    "apply_action",
    "register_family",
]
