"""A learned terminal value: the remaining cost of the state after a plan's last step, learned
from the transition buffers (`targets`: what each recorded state went on to cost; `model`: the
network, its training and its published artifact; `terminal`: the planners' terminal cost)."""
