# report: Figure 5 (success vs n and h per speed) from a sweep's MLflow runs.
defaults:
  - config
  - _self_

stage: report
report:
  experiment: null    # an MLflow experiment name; null = the newest sweep
  page: null          # a name: also publish the tables and heatmaps as docs/results/<page>.md
  results_dir: ${repo:}/docs/results

hydra:
  help:
    app_name: report
    header: |
      Build the paper's Figure 5 (success against n and h per speed) from a plan_eval
      sweep's MLflow runs: success_heatmaps.png, success_lines.png, success.csv, success.md.

      Main keys:
        report.experiment=<name>    the sweep's MLflow experiment (default: the newest with finished jobs)
        report.page=<name>          also publish the tables and heatmaps as docs/results/<name>.md

      Usage: python -m stages.report [key=value ...]   (or cav-report [key=value ...])
      Hydra's own options: --hydra-help; the composed config: --cfg job [--resolve]
