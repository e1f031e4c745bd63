"""Deep copies of simulator objects without the `copy` module's per-item cost.

`copy.deepcopy` of a plain object deep-copies its `__dict__` item by item, keys included: a
vehicle's thirty attribute names and scalar values were most of the ~700 calls an env copy
cost. `copy_instance` builds the same copy (a new instance whose attributes are deep copies,
registered in `memo` so that shared objects stay shared) while passing immutable values, and
the keys, through as they are: an immutable value is its own deep copy.
"""

from __future__ import annotations

import copy

import numpy as np

IMMUTABLE = frozenset({str, int, float, bool, type(None), np.float64, np.int64, np.bool_})
"""Types whose instances a deep copy may share: they cannot change."""


def deep(value, memo: dict):
    """`copy.deepcopy(value, memo)`, without the call for an immutable value (a tuple of
    immutable values included), and for a dict item by item through this function (registered in
    `memo` like deepcopy's)."""
    kind = type(value)
    if kind in IMMUTABLE:
        return value
    if kind is tuple and all(type(item) in IMMUTABLE for item in value):  # lane indices, colours
        return value
    if kind is dict:
        found = memo.get(id(value))
        if found is not None:
            return found
        out: dict = {}
        memo[id(value)] = out
        for key, item in value.items():
            out[key if type(key) in IMMUTABLE else copy.deepcopy(key, memo)] = deep(item, memo)
        return out
    return copy.deepcopy(value, memo)


def copy_instance(obj, memo: dict):
    """A deep copy of `obj`, a plain instance with a `__dict__` (no `__slots__`, no custom
    reduce): what `copy.deepcopy` would build, at a fraction of its cost."""
    twin = type(obj).__new__(type(obj))
    memo[id(obj)] = twin
    state = twin.__dict__
    for name, value in obj.__dict__.items():
        state[name] = deep(value, memo)
    return twin
