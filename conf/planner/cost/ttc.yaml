# The TTC cost of eq. 4-6 with each car covered by 3 circles (pipeline/planning/cost.py).
_target_: pipeline.planning.cost.TTCCost
t_safe_s: 5.0        # [s] TTCs at or above this cost nothing (the authors: 5 s)
d_s_m: 0.5           # [m] safety distance beyond the circles' radii
lam: 1.0             # weight of the road-edge terms (eq. 6's lambda)
edge_margin_m: 1.5   # [m] subtracted from the CAV's distance to an edge
circles: 3           # circles per 5 m x 2 m footprint
