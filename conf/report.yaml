# report: Figure 5 (success vs n and h per speed) from a sweep's MLflow runs.
defaults:
  - config
  - _self_

stage: report
report:
  experiment: null    # an MLflow experiment name; null = the newest sweep
