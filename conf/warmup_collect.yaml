# warmup_collect: random-action episodes (Algorithm 1, #1).
defaults:
  - config
  - _self_

stage: warmup_collect
episodes: 50    # the authors' 50 warm-up episodes

hydra:
  help:
    app_name: warmup_collect
    header: |
      Collect random-action episodes of CrashImminent-v0 into the warm-up transition
      buffer (Algorithm 1, #1). Writes paths.warmup_buffer (data/warmup.parquet) atomically.

      Main keys (key=value on the command line):
        episodes=50                 warm-up episodes (the authors' 50)
        seed=0                      the one seed every generator derives from
        warmup.speeds=[15,20,25]    nominal speeds the episodes cycle through [m/s] (default)
        warmup.families=[side_left,cut_in]   families they cycle through (default: every
                                    registered family, pipeline/sim/families)
        paths.data_dir=... paths.output_dir=...   move every read and write
        tracking.enabled=false      run without MLflow

      Usage: python -m stages.warmup_collect [key=value ...]   (or cav-warmup-collect [key=value ...])
      Hydra's own options: --hydra-help; the composed config: --cfg job [--resolve]
