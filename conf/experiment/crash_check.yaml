# @package _global_
# A collision in the predicted states (overlap, road edge) costs as a crash.
planner:
  cost:
    terms:
      crash:
        predicted: true
