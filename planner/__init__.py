"""Planning core of rolling-contacts.

Contact-location (rolling) planning, Eqs. (29)-(34), and critical-contact-force
allocation with friction cones, Eqs. (15)-(20), of Paljug, Yun and Kumar,
"Control of Rolling Contacts in Multi-Arm Manipulation" (1992), on
interchangeable solver backends.

>>> import json, planner
>>> plan = planner.plan(json.load(open("examples/paper.json")))  # doctest: +SKIP
"""

from typing import Any

from planner.errors import PlannerError, ProblemError, SolverError, SolverNotFound
from planner.models import (
    AllocationRequest,
    AllocationResult,
    ComparisonReport,
    Plan,
    PlanRequest,
)

__all__ = [
    "AllocationRequest",
    "AllocationResult",
    "ComparisonReport",
    "Plan",
    "PlanRequest",
    "PlannerError",
    "ProblemError",
    "SolverError",
    "SolverNotFound",
    "allocate",
    "compare",
    "plan",
]


def plan(request: PlanRequest | dict[str, Any], *, backend: str | None = None) -> Plan:
    """Plan palm orientations and contact forces along an object trajectory.

    See :func:`planner.planning.plan`.
    """
    from planner.planning import plan as _plan

    return _plan(request, backend=backend)


def allocate(request: AllocationRequest | dict[str, Any], *, backend: str | None = None
             ) -> AllocationResult:
    """Allocate contact forces at one instant. See :func:`planner.allocation.allocate`."""
    from planner.allocation import allocate as _allocate

    return _allocate(request, backend=backend)


def compare(request: Any, *, backends: list[str] | None = None, reference: str | None = None
            ) -> ComparisonReport:
    """Run one plan or allocation request on several backends. See :mod:`planner.comparison`."""
    from planner.comparison import compare as _compare

    return _compare(request, backends=backends, reference=reference)
