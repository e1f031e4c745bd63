# The pipeline: warm-up -> predictors -> planning -> retraining -> evaluation of the retrained model.
# `dvc repro` runs what changed; params are read from the Hydra configs in conf/.
# Every stage writes under data/ and outputs/dvc/ (its Hydra run dir holds metrics.json and figures).
# Deps list every code path a stage runs and params every key it reads, so a change anywhere
# a stage's result depends on reruns it (and a planner-only change leaves the first two cached).
stages:
  warmup_collect:
    cmd: python -m stages.warmup_collect hydra.run.dir=outputs/dvc/warmup_collect
    deps:
      - stages/warmup_collect.py
      - pipeline/sim
      - pipeline/data
      - pipeline/collect.py
      - pipeline/__init__.py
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
      - data/warmup.parquet
    metrics:
      - outputs/dvc/warmup_collect/metrics.json:
          cache: false

  train_predictors:
    cmd: python -m stages.train_predictors hydra.run.dir=outputs/dvc/train_predictors
    deps:
      - stages/train_predictors.py
      - pipeline/training.py
      - pipeline/predictors
      - pipeline/data
      - pipeline/reporting
      - pipeline/sim
      - pipeline/__init__.py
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
    outs:
      - outputs/models/linreg
    metrics:
      - outputs/dvc/train_predictors/metrics.json:
          cache: false
    plots:
      - outputs/dvc/train_predictors/training_curves.png:
          cache: false
      - outputs/dvc/train_predictors/prediction_examples.png:
          cache: false

  plan_eval:
    cmd: >-
      python -m stages.plan_eval hydra.run.dir=outputs/dvc/plan_eval
      paths.experience_file=data/dvc-experience/plan_eval.parquet
    deps:
      - stages/plan_eval.py
      - pipeline/evaluation.py
      - pipeline/stats.py
      - pipeline/planning
      - pipeline/sim
      - pipeline/predictors
      - pipeline/data
      - pipeline/collect.py
      - pipeline/__init__.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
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
      - conf/planner/mpc.yaml:
      - conf/planner/optimizer/random_shooting.yaml:
      - conf/planner/cost/ttc.yaml:
      - conf/scenario/mixed.yaml:
    outs:
      - data/dvc-experience/plan_eval.parquet
    metrics:
      - outputs/dvc/plan_eval/metrics.json:
          cache: false

  retrain:
    cmd: python -m stages.retrain hydra.run.dir=outputs/dvc/retrain paths.experience_dir=data/dvc-experience
    deps:
      - stages/retrain.py
      - pipeline/training.py
      - pipeline/evaluation.py
      - pipeline/stats.py
      - pipeline/predictors
      - pipeline/planning
      - pipeline/sim
      - pipeline/data
      - pipeline/reporting
      - pipeline/collect.py
      - pipeline/__init__.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
      - pipeline/tracking.py
      - data/warmup.parquet
      - data/dvc-experience/plan_eval.parquet
      - outputs/models/linreg
    params:
      - conf/config.yaml:
          - speed
          - n
          - h
          - seed
          - window
          - episodes
      - conf/retrain.yaml:
          - retrain
      - conf/predictor/linreg.yaml:
      - conf/planner/mpc.yaml:
      - conf/planner/optimizer/random_shooting.yaml:
      - conf/planner/cost/ttc.yaml:
      - conf/scenario/mixed.yaml:
    outs:
      - outputs/models/linreg-retrained
    metrics:
      - outputs/dvc/retrain/metrics.json:
          cache: false
    plots:
      - outputs/dvc/retrain/training_curves_retrained.png:
          cache: false

  plan_eval_retrained:
    cmd: >-
      python -m stages.plan_eval hydra.run.dir=outputs/dvc/plan_eval_retrained
      predictor.artifact=outputs/models/linreg-retrained
      paths.experience_file=data/dvc-experience-retrained/plan_eval.parquet
    deps:
      - stages/plan_eval.py
      - pipeline/evaluation.py
      - pipeline/stats.py
      - pipeline/planning
      - pipeline/sim
      - pipeline/predictors
      - pipeline/data
      - pipeline/collect.py
      - pipeline/__init__.py
      - pipeline/config.py
      - pipeline/components.py
      - pipeline/errors.py
      - pipeline/io.py
      - pipeline/stage.py
      - pipeline/tracking.py
      - outputs/models/linreg-retrained
    params:
      - conf/config.yaml:
          - speed
          - n
          - h
          - seed
          - window
      - conf/plan_eval.yaml:
          - episodes
      - conf/planner/mpc.yaml:
      - conf/planner/optimizer/random_shooting.yaml:
      - conf/planner/cost/ttc.yaml:
      - conf/scenario/mixed.yaml:
    outs:
      - data/dvc-experience-retrained/plan_eval.parquet
    metrics:
      - outputs/dvc/plan_eval_retrained/metrics.json:
          cache: false
