"""Clarabel's statuses and settings, one table each, used by every interface that drives it.

Statuses are the members of ``clarabel.SolverStatus`` (Clarabel's documented
``SolverStatus`` enum), keyed by name. ``NumericalError`` and
``InsufficientProgress`` are ``numerical_error`` through every interface: cvxpy
reports both as ``solver_error`` and the cvxpy backend maps that to
``numerical_error`` too.
"""

from __future__ import annotations

from typing import Any

from planner.backends.base import SolverSettings, lookup_status
from planner.status import Status

STATUS_MAP: dict[str, Status] = {
    "Unsolved": Status.failed,
    "Solved": Status.optimal,
    "PrimalInfeasible": Status.infeasible,
    # 1/2 |x|^2 is bounded below: dual infeasibility is a numerical artefact.
    "DualInfeasible": Status.failed,
    "AlmostSolved": Status.inaccurate,
    "AlmostPrimalInfeasible": Status.infeasible_inaccurate,
    "AlmostDualInfeasible": Status.failed,
    "MaxIterations": Status.max_iterations,
    "MaxTime": Status.time_limit,
    "NumericalError": Status.numerical_error,
    "InsufficientProgress": Status.numerical_error,
    "CallbackTerminated": Status.failed,
}

SETTINGS = SolverSettings(
    tolerance=("tol_gap_abs", "tol_gap_rel", "tol_feas"),
    max_iterations=("max_iter", 200),
    time_limit="time_limit",
    via={"cvxpy": {"tol_ktratio": 1e-8}, "native": {"verbose": False}},
)


def status_of(native: Any) -> Status:
    """Our status for a ``clarabel.SolverStatus`` (or its name)."""
    return lookup_status(STATUS_MAP, str(native), "Clarabel")
