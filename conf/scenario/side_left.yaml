# CrashImminent-v0 keys (pipeline/sim/config.py:ScenarioConfig holds all, with units).
family: side_left
speed: ${speed}
