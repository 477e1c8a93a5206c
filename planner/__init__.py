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


def allocate(request_or_points: Any, normals: Any = None, mu: Any = None, force: Any = None,
             moment: Any = 0.0, *, backend: str | None = None, **kwargs: Any) -> Any:
    """Allocate contact forces at one instant, from a request or from numpy arrays.

    ``planner.allocate(request)`` takes an :class:`AllocationRequest` (or its dict) and
    returns an :class:`AllocationResult` (:func:`planner.allocation.allocate`).
    ``planner.allocate(points, normals, mu, force, moment, *, objective=..., backend=...)``
    takes arrays in the style of ``qpsolvers.solve_qp`` and returns an
    :class:`~planner.allocation.Allocation` (:func:`planner.allocation.allocate_arrays`).
    """
    from planner import allocation

    if normals is None and mu is None and force is None and (
            isinstance(request_or_points, (AllocationRequest, dict))):
        if kwargs:
            raise ProblemError(next(iter(kwargs)), "give it in the request, not as an argument")
        return allocation.allocate(request_or_points, backend=backend)
    if normals is None or mu is None or force is None:
        raise ProblemError("normals" if normals is None else "mu" if mu is None else "force",
                           "required with contact points (planner.allocate(points, normals, "
                           "mu, force, moment))")
    return allocation.allocate_arrays(request_or_points, normals, mu, force, moment,
                                      backend=backend, **kwargs)


def compare(request: Any, *, backends: list[str] | None = None, reference: str | None = None
            ) -> ComparisonReport:
    """Run one plan or allocation request on several backends. See :mod:`planner.comparison`."""
    from planner.comparison import compare as _compare

    return _compare(request, backends=backends, reference=reference)
