# plan_eval: drive the CAV with the configured planner (Algorithm 1, #3) and score it.
defaults:
  - config
  - _self_

stage: plan_eval
episodes: 20    # the paper's 20 episodes per setting

hydra:
  help:
    app_name: plan_eval
    header: |
      Drive the CAV with the configured planner (Algorithm 1, #3) and measure crash
      avoidance: metrics.json (success rate, crashes by kind, min TTC, decision time) and the
      executed transitions as a new experience buffer (never overwritten).

      Main keys (the options of each group: "Configuration groups" below; each option with its
      one-line description: python -m pipeline.catalog):
        planner=<name> planner/optimizer=<name> planner/dynamics=<name> planner/cost=<name>
        +planner/cost/terms=<term>  add a cost term; planner.cost.terms.<term>.weight=... its weight
        +experiment=<name>          a named configuration (conf/experiment/)
        predictor=<name>            (predictor.source=<run id> to load from a tracking run)
        speed=20 n=30 h=3 episodes=20 seed=0
        jobs=2                      processes sharing the episodes (default 0: every core)
        scenario=<family>           scenario.<family>.<key>=... a family's own keys
        record=true                 an animated GIF of the first episode
        -m speed=15,20,25 n=5,10,20,30 h=1,3,5,7,10   a sweep

      Usage: python -m stages.plan_eval [key=value ...]   (or cav-plan-eval [key=value ...])
      Hydra's own options: --hydra-help; the composed config: --cfg job [--resolve]
