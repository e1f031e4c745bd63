# @package planner.terminal_value
# The learned terminal value (pipeline/value/terminal.py): weight x V(the plan's end state),
# discounted to the end of the rollout, added to each plan's cost. V is the remaining cost the
# `train_value` stage learned from the warm-up and planning experience.
_target_: pipeline.value.terminal.TerminalValue
artifact: ${value.artifact}   # the value's folder (value.pt, manifest.json)
weight: 1.0
spread: 0.0                   # + spread x the ensemble members' spread of V: pessimism where they disagree
