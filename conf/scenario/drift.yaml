# CrashImminent-v0 keys (pipeline/sim/config.py:ScenarioConfig holds all, with units).
family: drift
speed: ${speed}
