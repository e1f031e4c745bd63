# Sweeps on Ray (pip install .[ray]); this file replaces the plugin's own `ray` config.
#   python -m stages.plan_eval -m hydra/launcher=ray hydra.launcher.ray.init.address=<head-ip>:6379 speed=15,20,25 ...
#   RAY_ADDRESS=<head-ip>:6379 python -m stages.plan_eval -m hydra/launcher=ray ...
# With no address a local Ray instance is started on this machine: loopback only, with Ray's
# token (pipeline.sweep.LocalRayCallback; docs/scaling.md).
_target_: hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher

ray:
  init:
    address: ${oc.env:RAY_ADDRESS,null}
    object_store_memory: null   # Ray's default; the plugin's own 75 MB cap is refused by an existing cluster
  remote:
    num_cpus: 1   # one job per core
