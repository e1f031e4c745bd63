"""Errors shared across layers: each names the key or file at fault, so a stage can print it
as one line. `Terminated` is what SIGTERM raises inside a stage (see `pipeline.stage.main_of`)."""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration key is unknown or its value is invalid; the message names the key."""


class StageInputError(RuntimeError):
    """An input or output of a stage is missing, of the wrong type, empty or not writable."""


class NonFiniteError(ValueError):
    """A computed value (a metric, a weight) is NaN or infinite: it is refused, never published."""


class Terminated(BaseException):
    """SIGTERM (e.g. Slurm preemption) arrived: unwind like Ctrl-C so runs and files close."""
