# retrain: refit on warm-up + planning experience, compare before/after (same seeds).
defaults:
  - config
  - _self_

stage: retrain
retrain:
  from_scratch: false
  epochs: 30
  lr: 1.0e-3

hydra:
  help:
    app_name: retrain
    header: |
      Refit the predictors on warm-up + every planning experience buffer, publish them
      in a new folder (predictor.artifact + '-retrained', never the model a run used) and compare
      before/after: prediction errors on the same validation episodes, success on the same seeds.

      Main keys:
        retrain.from_scratch=false  continue from the previous weights (true: train anew)
        retrain.epochs=30 retrain.lr=1e-3 retrain.eval_episodes=${episodes}  (0: skip the success check)
        predictor=linreg|fcn|lstm

      Usage: python -m stages.retrain [key=value ...]   (or cav-retrain [key=value ...])
      Hydra's own options: --hydra-help; the composed config: --cfg job [--resolve]
