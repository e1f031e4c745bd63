# regulatory_report: the regulation's criteria cell by cell, from a plan_eval sweep over the grids.
defaults:
  - config
  - _self_

stage: regulatory_report
regulatory:
  experiments: []            # MLflow sweep experiments; [] = the newest plan_eval sweep with named configurations
  reference: cc_driver       # its avoided cells are "preventable" (UN R157's careful and competent driver)
  baseline: keep             # must collide in every must-avoid cell (keep/keep)
  candidates: [default]      # configurations whose targets are checked (conf/configuration/<name>.yaml)
  results_dir: ${repo:}/docs/results
  page: regulatory

hydra:
  help:
    app_name: regulatory_report
    header: |
      Judge a plan_eval sweep over the regulatory grids cell by cell against UN R157's careful and
      competent driver: per-family summaries, target checks, the cells lost against it, pass/fail
      matrices (tables and figures) and criticality, as docs/results/regulatory.md and in MLflow.

      Main keys:
        regulatory.experiments=[<name>,...]   the sweeps (default: the newest with +configuration runs)
        regulatory.candidates=[default,paper]   whose targets are checked
        regulatory.reference=cc_driver regulatory.baseline=keep

      Usage: python -m stages.regulatory_report [key=value ...]
      Hydra's own options: --hydra-help; the composed config: --cfg job [--resolve]
