"""Errors of the planning core, and the one helper that names a field from a pydantic path.

One base class, :class:`PlannerError`, and a few meaningful subclasses. Native
solver exceptions never leak past a backend: they are wrapped in
:class:`SolverError` with ``raise ... from exc``. :func:`field_path` is the one
rule for turning a pydantic error location into the field a person named
(the service imports it too).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any


class PlannerError(Exception):
    """Base class of every error raised by :mod:`planner`.

    The service answers a ``PlannerError`` with a 4xx naming the problem; anything
    else is a bug, logged and answered 500.
    """


class ProblemError(PlannerError, ValueError):
    """Bad input: a field has the wrong size, is not finite, or is out of range.

    Parameters
    ----------
    field:
        Dotted path of the offending field (``"object.mass"``), or ``""``.
    message:
        What is wrong with it, readable by a person.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)


class SolverNotFound(PlannerError, LookupError):
    """The requested backend is unknown or its package is not installed."""

    def __init__(self, name: str, installed: list[str]) -> None:
        self.name = name
        self.installed = list(installed)
        super().__init__(
            f"backend {name!r} is not installed; installed backends: {', '.join(installed)}"
        )


class SolverError(PlannerError, RuntimeError):
    """A solver failed in a way that is not a status (crash, bad license, ...)."""


# ----------------------------------------------------------------------------- field paths

_TYPE_NAMES = frozenset({"float", "int", "str", "bool", "list", "dict", "tuple", "none"})


def is_union_label(part: object) -> bool:
    """Whether a pydantic error-location part names a union member, not a field.

    pydantic labels the member of a union that failed: ``"list[constrained-float]"``,
    ``"constrained-float"``, ``"function-after[...]"``, or a bare type name (``"float"``).
    Field names in our models are identifiers, and list indices are ints.
    """
    return isinstance(part, str) and (
        "[" in part or part.startswith(("constrained-", "function-")) or part in _TYPE_NAMES
    )


def field_path(loc: Sequence[str | int]) -> str:
    """Return the dotted field path of a pydantic error location, union labels stripped.

    >>> field_path(("critical_force", "list[constrained-float]", 3))
    'critical_force.3'
    """
    return ".".join(str(p) for p in loc if not is_union_label(p))


def deepest_error(errors: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """Return the error whose field path is longest: in a union, the branch that got furthest.

    ``errors`` is pydantic's ``ValidationError.errors()``; ties keep the first.
    """
    return max(errors, key=lambda e: len([p for p in e["loc"] if not is_union_label(p)]))
