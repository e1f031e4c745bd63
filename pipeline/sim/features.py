"""Feature names of the observation and of the predicted states, and where they sit.

Every consumer finds a feature by name (`span(STATE_FEATURES, "x", "y")`), never by a
column number written by hand.
"""

from __future__ import annotations

STATE_FEATURES = ("x", "y", "vx", "vy", "ax", "ay")
"""Physical state of one vehicle: position [m], velocity [m/s], acceleration [m/s^2]."""
CONTROL_FEATURES = ("throttle", "steering", "brake")
"""The CAV's control commands: pedals in [0, 1], steering wheel in [-1, 1]."""
OBS_FEATURES = STATE_FEATURES + CONTROL_FEATURES
"""Columns of one observation row (HDV rows have zeros in the control columns)."""


def span(features: tuple[str, ...], first: str, last: str | None = None) -> slice:
    """The slice of `features` from `first` to `last` (inclusive; adjacent features)."""
    start = features.index(first)
    stop = features.index(last or first) + 1
    return slice(start, stop)


POSITION = span(STATE_FEATURES, "x", "y")
VELOCITY = span(STATE_FEATURES, "vx", "vy")
ACCELERATION = span(STATE_FEATURES, "ax", "ay")
STATE = span(OBS_FEATURES, "x", "ay")
CONTROLS = span(OBS_FEATURES, "throttle", "brake")
STEERING = OBS_FEATURES.index("steering")
