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

      Main keys:
        planner=mpc|cem|mpc_paper|oracle|oracle_cem|noop|brake|idm
        predictor=linreg|fcn|lstm   (predictor.source=<run id> to load from a tracking run)
        speed=20 n=30 h=3 episodes=20 seed=0
        scenario=mixed|<family>     the families: "scenario" under Configuration groups below
        scenario.cut_in.brake_mps2=4   a family's own keys: scenario.<family>.<key>
        planner/optimizer=random_shooting|cem   planner/cost=ttc|paper
        planner.crash_check=true    a predicted collision (overlap, road edge) costs as a crash
        planner.cost.t_safe_s=5 planner.cost.d_s_m=0.5 planner.cost.lam=1 planner.cost.circles=3
        record=true                 an animated GIF of the first episode
        -m speed=15,20,25 n=5,10,20,30 h=1,3,5,7,10   the paper's grid as a sweep

      Usage: python -m stages.plan_eval [key=value ...]   (or cav-plan-eval [key=value ...])
      Hydra's own options: --hydra-help; the composed config: --cfg job [--resolve]
