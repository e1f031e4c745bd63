"""Model-based RL crash avoidance for a CAV (Dong, Chen & Labi), on highway-env.

Importing the package registers the `CrashImminent-v0` gymnasium environment.
"""

import gymnasium

from pipeline.sim import ENV_ID

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="pipeline.sim.env:CrashImminentEnv")
