# The authors' cost: one circle per vehicle, safety distance 2 m, lambda 0.3.
_target_: pipeline.planning.cost.TTCCost
t_safe_s: 5.0
d_s_m: 2.0
lam: 0.3
edge_margin_m: 1.0
circles: 1
