# The paper's planner with the authors' cost: one circle per vehicle, d_s 2 m, lambda 0.3.
name: mpc_paper
kind: mpc
optimizer: random_shooting
cost:
  T_safe: 5.0
  d_s: 2.0
  lambda: 0.3
  discount: 0.99
  edge_margin_m: 1.0
  circles: 1
