# The root config every stage composes (each stage's own file adds its defaults on top).
# Keys with the paper's names sit at the top; the groups interpolate them.
defaults:
  - app_schema
  - paths: default
  - scenario: mixed
  - predictor: fcn
  - planner: escape
  - peer: ppo             # a model-free peer (train_peer; plan_eval planner=sb3)
  - override hydra/launcher: parallel
  - _self_

speed: 20.0     # [m/s] initial average speed (paper: 15, 20, 25)
n: 30           # sampled action sequences per decision (escape: per CEM iteration; paper: 5, 10, 20, 30)
h: 10           # planning horizon [steps of 0.05 s] (paper: 1, 3, 5, 7, 10; +experiment=paper: 3)
episodes: 20    # episodes of the stage
seed: 0         # the one seed; every generator derives from it
window: 5       # predictor history window [steps] (paper: 5)
stage: ???      # set by each stage's config file

tracking:
  enabled: true
  experiment: crash-avoidance

record: false   # plan_eval: save an animated GIF of the first episode
jobs: 0         # plan_eval: processes sharing the episodes (0: every core; 1 in a parallel sweep's job); results do not depend on it

warmup: {}      # defaults: the paper's speeds and every registered family (pipeline/config.py:WarmupConfig);
                # set warmup.speeds / warmup.families here or on the command line to change them

hydra:
  run:
    dir: ${paths.output_dir}/runs/${stage}/${now:%Y-%m-%d_%H-%M-%S}_${run_tag:}   # unique even within one second
  sweep:
    dir: ${paths.output_dir}/multirun/${stage}/${now:%Y-%m-%d_%H-%M-%S}_${run_tag:}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    mlflow_sweep:
      _target_: pipeline.sweep.MlflowSweepCallback
    local_ray:
      _target_: pipeline.sweep.LocalRayCallback
