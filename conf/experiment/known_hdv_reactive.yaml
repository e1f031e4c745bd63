# @package _global_
# known_hdv that knows an HDV's future only once its error shows (no foresight): a diagnostic.
defaults:
  - known_hdv

planner:
  dynamics:
    reactive: true
