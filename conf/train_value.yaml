# train_value: learn the terminal value from the warm-up and planning experience buffers.
defaults:
  - config
  - _self_

stage: train_value

hydra:
  help:
    app_name: train_value
    header: |
      Learn the terminal value: the remaining cost (the planner's own step costs, discounted,
      plus a crash) of each CAV state in the warm-up buffer and every experience buffer in
      paths.experience_dir, by an ensemble of small networks; publishes value.pt and
      manifest.json to value.artifact and reports, on held-out episodes, the Spearman
      correlation of the predicted and the realised remaining cost.

      Main keys:
        value.artifact=...          the folder it publishes (default: <models_dir>/value)
        value.warmup=true           learn from the warm-up buffer (random actions)
        value.experience=true       learn from the experience buffers in paths.experience_dir
        value.discount=0.98 value.crash_cost=1e6 value.vehicles=6
        value.kind=mc|fitted_q      Monte Carlo (the recorded drivers' value) or fitted Q (V = min over the 9 actions)
        value.iterations=20         fitted_q: its Bellman backups
        value.members=3 value.hidden=64 value.epochs=60 value.lr=1e-3
        planner=escape              whose cost terms define the step cost
        paths.experience_dir=...    the planning experience to read (written by plan_eval, retrain)

      A planner uses it with +planner/terminal_value=learned (planner.terminal_value.weight=0.001 and .spread=1 by default).

      Usage: python -m stages.train_value [key=value ...]   (or cav-train-value [key=value ...])
      Hydra's own options: --hydra-help; the composed config: --cfg job [--resolve]
