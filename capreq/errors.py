"""Named errors: each says which file, field, task or capability is at fault."""

from __future__ import annotations


class CapreqError(Exception):
    """Base of every error capreq raises on bad input."""


class ConfigError(CapreqError, ValueError):
    """A config file or field is invalid."""


class DataError(CapreqError, ValueError):
    """An input table or array is malformed (shape, column, value)."""


class InfeasibleError(CapreqError):
    """An optimization problem has no feasible point; the message names the binding limit."""


class UnboundedError(CapreqError):
    """An optimization problem is unbounded; the message names the free direction."""


class NotFittedError(CapreqError, AttributeError):
    """A learner was used before `fit`."""


class ExperimentBusyError(CapreqError):
    """Another capreq process is writing into the same experiment folder (the message names its PID)."""
