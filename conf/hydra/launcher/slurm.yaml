# Sweeps on a Slurm cluster through submitit (pip install .[slurm]):
#   python -m stages.plan_eval -m hydra/launcher=slurm hydra.launcher.partition=<partition> speed=15,20,25 ...
# hydra/launcher=submitit_slurm is the plugin's own config; submitit_local runs the same jobs locally.
# Point MLFLOW_TRACKING_URI at a shared `mlflow server` so that nodes need no shared disk for tracking.
defaults:
  - submitit_slurm

timeout_min: 60
cpus_per_task: 1
mem_gb: 4
nodes: 1
tasks_per_node: 1
array_parallelism: 64
partition: null
