# report: Figure 5 (success vs n and h per speed) from a sweep's MLflow runs.
defaults:
  - config
  - _self_

stage: report
report:
  experiment: null    # an MLflow experiment name; null = the newest sweep

hydra:
  help:
    app_name: report
    header: |
      Build the paper's Figure 5 (success against n and h per speed) from a plan_eval
      sweep's MLflow runs: success_heatmaps.png, success_lines.png, success.csv, success.md.

      Main keys:
        report.experiment=<name>    the sweep's MLflow experiment (default: the newest with finished jobs)

      Usage: python -m stages.report [key=value ...]   (or cav-report [key=value ...])
      Hydra's own options: --hydra-help; the composed config: --cfg job [--resolve]
