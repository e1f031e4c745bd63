# CrashImminent-v0 keys (pipeline/sim/config.py:ScenarioConfig holds all, with units).
# A deterministic grid (pipeline/sim/families/grid.py): one episode per cell; scenario.r157_cut_out.cell=<id> runs one.
family: r157_cut_out
speed: ${speed}
