# train_predictors: fit f_CAV(X, A) and f_HDV(X) on the warm-up buffer (Algorithm 1, #2).
defaults:
  - config
  - _self_

stage: train_predictors

hydra:
  help:
    app_name: train_predictors
    header: |
      Train the state predictors f_CAV(X, A) and f_HDV(X) on the warm-up buffer
      (Algorithm 1, #2); publishes the pair (cav.pt, hdv.pt, manifest.json) to predictor.artifact
      and writes the training curves (Figure 3) and prediction examples (Figure 4).

      Main keys:
        predictor=linreg|fcn|lstm   the network (group; predictor.epochs, predictor.lr, predictor.net.hidden...)
        predictor=ensemble          predictor.base=linreg|fcn|lstm, predictor.members=5, predictor.probabilistic=false
        predictor.loss_steps=1      train on the model's own K-step rollout (1: the one-step loss)
        window=5                    history window [steps]
        seed=0
        paths.warmup_buffer=...     the buffer to read (written by warmup_collect)

      Usage: python -m stages.train_predictors [key=value ...]   (or cav-train-predictors [key=value ...])
      Hydra's own options: --hydra-help; the composed config: --cfg job [--resolve]
