# CrashImminent-v0 keys (pipeline/sim/config.py:ScenarioConfig holds all, with units).
family: lead_brake
speed: ${speed}
