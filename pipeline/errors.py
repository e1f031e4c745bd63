"""Errors shared across layers. Every error that means bad input, not a bug, derives from
`UserError` and names the key or file at fault, so that a stage prints it as one line
(`pipeline.stage.main_of`). `Terminated` is what SIGTERM raises inside a stage."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class UserError(Exception):
    """Bad input (a config value, a file, a tracking store, an output folder): the message names
    the key or file and says what is wrong. A stage reports it as one line and exits 1."""


class ConfigError(UserError, ValueError):
    """A configuration key is unknown or its value is invalid; the message names the key."""


class StageInputError(UserError, RuntimeError):
    """An input or output of a stage is missing, of the wrong type, empty or not writable."""


class NonFiniteError(UserError, ValueError):
    """A computed value (a metric, a weight) is NaN or infinite: it is refused, never published."""


class Terminated(BaseException):
    """SIGTERM (e.g. Slurm preemption) arrived: unwind like Ctrl-C so runs and files close."""


class Refused(BaseException):
    """Carries a `UserError` out of a Hydra callback, which would turn an `Exception` into a
    warning and carry on: the stage entry point prints the error as one line and exits 1."""

    def __init__(self, error: UserError):
        super().__init__(str(error))
        self.error = error


def nearest(key: str, valid: Iterable[str]) -> str | None:
    """The valid name nearest to `key` (difflib's closest match), or None when none is near."""
    hint = difflib.get_close_matches(str(key), sorted(valid), n=1)
    return hint[0] if hint else None


def did_you_mean(key: str, valid: Iterable[str], prefix: str = "") -> str:
    """The tail of an unknown-key error: "; did you mean `<prefix><nearest>`?", or the valid
    keys (sorted) when none is near."""
    valid = sorted(valid)
    near = nearest(key, valid)
    return f"; did you mean `{prefix}{near}`?" if near is not None else f"; valid keys here: {valid}"
