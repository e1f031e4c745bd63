# @package _global_
# UN R157's careful and competent driver model (conf/planner/cc_driver.yaml): the regulation's reference.
configuration: cc_driver
defaults:
  - override /planner: cc_driver
