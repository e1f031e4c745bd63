# CrashImminent-v0 keys (pipeline/sim/config.py:ScenarioConfig holds all, with units).
defaults:
  - scenario_schema
  - _self_

family: mixed
speed: ${speed}
