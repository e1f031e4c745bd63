# @package _global_
# keep/keep every step (conf/planner/noop.yaml): the baseline a grid's "must avoid" cells must make collide.
configuration: keep
defaults:
  - override /planner: noop
