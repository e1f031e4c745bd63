# @package _global_
# Tune the TTC cost for success rate with Optuna (TPE), every trial a child run in MLflow.
defaults:
  - override /hydra/sweeper: optuna

seed: 1
episodes: 20

hydra:
  sweeper:
    direction: maximize
    study_name: tune_cost
    storage: null
    n_trials: 20
    n_jobs: 2          # trials per batch, run by the launcher (parallel by default)
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 0
    params:
      planner.cost.terms.ttc.t_safe_s: interval(1.0, 8.0)
      planner.cost.terms.ttc.d_s_m: interval(0.1, 2.0)
      planner.cost.terms.road_edges.weight: interval(0.1, 3.0)
      planner.cost.terms.ttc.circles: choice(1, 3)
