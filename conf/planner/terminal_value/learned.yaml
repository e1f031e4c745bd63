# @package planner.terminal_value
# The learned terminal value (pipeline/value/terminal.py): weight x V(the plan's end state),
# discounted to the end of the rollout, added to each plan's cost. V is the remaining cost the
# `train_value` stage learned from the warm-up and planning experience. The defaults are the
# measured ones (docs/planners.md, "The learned terminal value"): the weight chosen on validation
# episodes (plan_eval seed=1), and the pessimism that, pooled over three training seeds, gained
# over none on both presets and every episode seed measured.
_target_: pipeline.value.terminal.TerminalValue
artifact: ${value.artifact}   # the value's folder (value.pt, manifest.json)
weight: 0.001
spread: 1.0                   # + spread x the ensemble members' spread of V: pessimism where they disagree
