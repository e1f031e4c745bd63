# The main job (`bash scripts/main.sh`): the default method from warm-up to its retrained pair,
# and, on the same evaluation episodes (seed 0, `episodes` a speed at 15, 20 and 25 m/s), the
# paper's method and the reference drivers; `python -m pipeline.summary` prints the table.
# `dvc repro` runs what changed; params are read from the Hydra configs in conf/. Deps list every
# code path a stage runs and params every key it reads, so a change anywhere a stage's result
# depends on reruns it (a planner-only change leaves the warm-up and the training cached).
# Evaluations are Hydra multiruns (one job a speed, two at a time); every job is an MLflow run.
stages:
  warmup_collect:  # random actions at the paper's speeds, every family
    cmd: python -m stages.warmup_collect hydra.run.dir=outputs/dvc/warmup_collect
    deps:
      - stages/warmup_collect.py
      - pipeline/sim
      - pipeline/data
      - pipeline/collect.py
      - pipeline/__init__.py
      - pipeline/checks.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
      - pipeline/tracking.py
    params:
      - conf/config.yaml:
          - seed
          - warmup
      - conf/warmup_collect.yaml:
          - episodes
      - conf/scenario/mixed.yaml:
    outs:
      - data/warmup.parquet:
          persist: true  # replaced atomically by the stage: an interrupted run keeps the previous one
    metrics:
      - outputs/dvc/warmup_collect/metrics.json:
          cache: false

  train_predictors:  # the default pair (fcn) on the warm-up
    cmd: python -m stages.train_predictors hydra.run.dir=outputs/dvc/train_predictors
    deps:
      - stages/train_predictors.py
      - pipeline/training.py
      - pipeline/predictors
      - pipeline/data
      - pipeline/reporting
      - pipeline/sim
      - pipeline/__init__.py
      - pipeline/checks.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
      - pipeline/tracking.py
      - data/warmup.parquet
    params:
      - conf/config.yaml:
          - seed
          - window
      - conf/predictor/fcn.yaml:
    outs:
      - outputs/models/fcn:
          persist: true  # swapped in whole by the stage: an interrupted run keeps the previous pair
    metrics:
      - outputs/dvc/train_predictors/metrics.json:
          cache: false
    plots:
      - outputs/dvc/train_predictors/training_curves.png:
          cache: false

  plan_eval:  # the default planner with the warm-up pair
    cmd: >-
      python -m stages.plan_eval -m speed=15,20,25
      hydra.sweep.dir=outputs/dvc/plan_eval paths.experience_dir=data/dvc-experience/plan_eval
      tracking.sweep_experiment=crash-avoidance/main-job
    deps:
      - stages/plan_eval.py
      - pipeline/evaluation.py
      - pipeline/criticality.py
      - pipeline/episodes.py
      - pipeline/stats.py
      - pipeline/planning
      - pipeline/sim
      - pipeline/predictors
      - pipeline/data
      - pipeline/collect.py
      - pipeline/__init__.py
      - pipeline/checks.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
      - pipeline/sweep.py
      - pipeline/tracking.py
      - outputs/models/fcn
    params:
      - conf/config.yaml:
          - speed
          - n
          - h
          - seed
          - window
      - conf/plan_eval.yaml:
          - episodes
      - conf/scenario/mixed.yaml:
      - conf/planner/mpc.yaml:
      - conf/planner/escape.yaml:
      - conf/planner/optimizer/cem.yaml:
      - conf/planner/cost/ttc.yaml:
      - conf/planner/cost/terms/envelope.yaml:
      - conf/planner/dynamics/learned.yaml:
    outs:
      - data/dvc-experience/plan_eval

  retrain:  # the rounds: collect with the current pair at seeds no evaluation uses, refit on everything
    cmd: >-
      python -m stages.retrain hydra.run.dir=outputs/dvc/retrain
      paths.experience_dir=data/dvc-experience/retrain retrain.eval_episodes=0 retrain.replace=true
    deps:
      - stages/retrain.py
      - pipeline/retraining.py
      - pipeline/training.py
      - pipeline/evaluation.py
      - pipeline/criticality.py
      - pipeline/episodes.py
      - pipeline/stats.py
      - pipeline/planning
      - pipeline/sim
      - pipeline/predictors
      - pipeline/data
      - pipeline/collect.py
      - pipeline/__init__.py
      - pipeline/checks.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
      - pipeline/sweep.py
      - pipeline/tracking.py
      - pipeline/reporting
      - data/warmup.parquet
      - outputs/models/fcn
    params:
      - conf/config.yaml:
          - speed
          - n
          - h
          - seed
          - window
      - conf/scenario/mixed.yaml:
      - conf/retrain.yaml:
          - retrain
      - conf/predictor/fcn.yaml:
      - conf/planner/mpc.yaml:
      - conf/planner/escape.yaml:
      - conf/planner/optimizer/cem.yaml:
      - conf/planner/cost/ttc.yaml:
      - conf/planner/cost/terms/envelope.yaml:
      - conf/planner/dynamics/learned.yaml:
    outs:
      - outputs/models/fcn-retrained:
          persist: true
      - data/dvc-experience/retrain
    metrics:
      - outputs/dvc/retrain/metrics.json:
          cache: false

  plan_eval_retrained:  # the default method: the default planner with the retrained pair
    cmd: >-
      python -m stages.plan_eval -m speed=15,20,25 predictor.artifact=outputs/models/fcn-retrained
      hydra.sweep.dir=outputs/dvc/plan_eval_retrained paths.experience_dir=data/dvc-experience/plan_eval_retrained
      tracking.sweep_experiment=crash-avoidance/main-job
    deps:
      - stages/plan_eval.py
      - pipeline/evaluation.py
      - pipeline/criticality.py
      - pipeline/episodes.py
      - pipeline/stats.py
      - pipeline/planning
      - pipeline/sim
      - pipeline/predictors
      - pipeline/data
      - pipeline/collect.py
      - pipeline/__init__.py
      - pipeline/checks.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
      - pipeline/sweep.py
      - pipeline/tracking.py
      - outputs/models/fcn-retrained
    params:
      - conf/config.yaml:
          - speed
          - n
          - h
          - seed
          - window
      - conf/plan_eval.yaml:
          - episodes
      - conf/scenario/mixed.yaml:
      - conf/planner/mpc.yaml:
      - conf/planner/escape.yaml:
      - conf/planner/optimizer/cem.yaml:
      - conf/planner/cost/ttc.yaml:
      - conf/planner/cost/terms/envelope.yaml:
      - conf/planner/dynamics/learned.yaml:
    outs:
      - data/dvc-experience/plan_eval_retrained

  train_paper:  # the paper's pair (linreg) on the same warm-up
    cmd: python -m stages.train_predictors +experiment=paper hydra.run.dir=outputs/dvc/train_paper
    deps:
      - stages/train_predictors.py
      - pipeline/training.py
      - pipeline/predictors
      - pipeline/data
      - pipeline/reporting
      - pipeline/sim
      - pipeline/__init__.py
      - pipeline/checks.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
      - pipeline/tracking.py
      - data/warmup.parquet
    params:
      - conf/config.yaml:
          - seed
          - window
      - conf/predictor/linreg.yaml:
      - conf/experiment/paper.yaml:
    outs:
      - outputs/models/linreg:
          persist: true

  eval_paper:  # the paper's method on the same episodes
    cmd: >-
      python -m stages.plan_eval -m speed=15,20,25 +experiment=paper
      hydra.sweep.dir=outputs/dvc/eval_paper paths.experience_dir=data/dvc-experience/eval_paper
      tracking.sweep_experiment=crash-avoidance/main-job
    deps:
      - stages/plan_eval.py
      - pipeline/evaluation.py
      - pipeline/criticality.py
      - pipeline/episodes.py
      - pipeline/stats.py
      - pipeline/planning
      - pipeline/sim
      - pipeline/predictors
      - pipeline/data
      - pipeline/collect.py
      - pipeline/__init__.py
      - pipeline/checks.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
      - pipeline/sweep.py
      - pipeline/tracking.py
      - outputs/models/linreg
    params:
      - conf/config.yaml:
          - speed
          - n
          - h
          - seed
          - window
      - conf/plan_eval.yaml:
          - episodes
      - conf/scenario/mixed.yaml:
      - conf/experiment/paper.yaml:
      - conf/planner/mpc_paper.yaml:
      - conf/planner/optimizer/random_shooting.yaml:
      - conf/planner/cost/paper.yaml:
    outs:
      - data/dvc-experience/eval_paper

  eval_brake:  # a reference: full braking when a TTC falls below its threshold
    cmd: >-
      python -m stages.plan_eval -m speed=15,20,25 planner=brake
      hydra.sweep.dir=outputs/dvc/eval_brake paths.experience_dir=data/dvc-experience/eval_brake
      tracking.sweep_experiment=crash-avoidance/main-job
    deps:
      - stages/plan_eval.py
      - pipeline/evaluation.py
      - pipeline/criticality.py
      - pipeline/episodes.py
      - pipeline/stats.py
      - pipeline/planning
      - pipeline/sim
      - pipeline/predictors
      - pipeline/data
      - pipeline/collect.py
      - pipeline/__init__.py
      - pipeline/checks.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
      - pipeline/sweep.py
      - pipeline/tracking.py
    params:
      - conf/config.yaml:
          - speed
          - n
          - h
          - seed
          - window
      - conf/plan_eval.yaml:
          - episodes
      - conf/scenario/mixed.yaml:
      - conf/planner/brake.yaml:
    outs:
      - data/dvc-experience/eval_brake

  eval_cc_driver:  # a reference: UN R157's careful and competent driver
    cmd: >-
      python -m stages.plan_eval -m speed=15,20,25 planner=cc_driver
      hydra.sweep.dir=outputs/dvc/eval_cc_driver paths.experience_dir=data/dvc-experience/eval_cc_driver
      tracking.sweep_experiment=crash-avoidance/main-job
    deps:
      - stages/plan_eval.py
      - pipeline/evaluation.py
      - pipeline/criticality.py
      - pipeline/episodes.py
      - pipeline/stats.py
      - pipeline/planning
      - pipeline/sim
      - pipeline/predictors
      - pipeline/data
      - pipeline/collect.py
      - pipeline/__init__.py
      - pipeline/checks.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
      - pipeline/sweep.py
      - pipeline/tracking.py
    params:
      - conf/config.yaml:
          - speed
          - n
          - h
          - seed
          - window
      - conf/plan_eval.yaml:
          - episodes
      - conf/scenario/mixed.yaml:
      - conf/planner/cc_driver.yaml:
    outs:
      - data/dvc-experience/eval_cc_driver

  summary:  # the table, on the same episodes
    cmd: python -m pipeline.summary
    deps:
      - pipeline/summary.py
      - pipeline/episodes.py
      - pipeline/stats.py
      - data/dvc-experience/plan_eval
      - data/dvc-experience/plan_eval_retrained
      - data/dvc-experience/eval_paper
      - data/dvc-experience/eval_brake
      - data/dvc-experience/eval_cc_driver
      - outputs/models/fcn-retrained
    # no outs: the table holds decision times, which differ run to run (outputs/dvc/summary.md
    # is written all the same); a hashed output would leave dvc.lock modified after every run
