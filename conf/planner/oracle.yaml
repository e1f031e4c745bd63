# Random shooting on copies of the true simulator: the ceiling at this n, h.
defaults:
  - mpc
  - _self_

name: oracle
dynamics:
  _target_: pipeline.planning.dynamics.TrueDynamics
