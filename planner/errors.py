"""Errors of the planning core.

One base class, :class:`PlannerError`, and a few meaningful subclasses. Native
solver exceptions never leak past a backend: they are wrapped in
:class:`SolverError` with ``raise ... from exc``.
"""

from __future__ import annotations


class PlannerError(Exception):
    """Base class of every error raised by :mod:`planner`."""


class ProblemError(PlannerError, ValueError):
    """Bad input: a field has the wrong size, is not finite, or is out of range.

    Parameters
    ----------
    field:
        Dotted path of the offending field (``"object.mass"``), or ``""``.
    message:
        What is wrong with it, readable by a person.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)


class SolverNotFound(PlannerError, LookupError):
    """The requested backend is unknown or its package is not installed."""

    def __init__(self, name: str, installed: list[str]):
        self.name = name
        self.installed = list(installed)
        super().__init__(
            f"backend {name!r} is not installed; installed backends: {', '.join(installed)}"
        )


class SolverError(PlannerError, RuntimeError):
    """A solver failed in a way that is not a status (crash, bad license, ...)."""
