# CrashImminent-v0 keys (pipeline/sim/config.py:ScenarioConfig holds all, with units).
# A deterministic grid (pipeline/sim/families/grid.py): one episode per cell; scenario.ncap_ccrb.cell=<id> runs one.
family: ncap_ccrb
speed: ${speed}
