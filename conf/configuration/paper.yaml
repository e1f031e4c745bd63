# @package _global_
# The paper's method (conf/experiment/paper.yaml): random shooting, n=30, h=3, the linear-regression pair.
configuration: paper
defaults:
  - /experiment: paper
