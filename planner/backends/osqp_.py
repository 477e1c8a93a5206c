"""OSQP's statuses and settings, one table each, used by every interface that drives OSQP.

Statuses are OSQP's documented ``status_val`` constants (``osqp.SolverStatus``,
https://osqp.org/docs/interfaces/status_values.html), keyed by name. Settings are
OSQP >= 1.0 names: ``polishing`` (``polish`` is the deprecated alias).
"""

from __future__ import annotations

from typing import Any

from planner.backends.base import SolverSettings, lookup_status
from planner.status import Status

STATUS_MAP: dict[str, Status] = {
    "OSQP_SOLVED": Status.optimal,
    "OSQP_SOLVED_INACCURATE": Status.inaccurate,
    "OSQP_PRIMAL_INFEASIBLE": Status.infeasible,
    "OSQP_PRIMAL_INFEASIBLE_INACCURATE": Status.infeasible_inaccurate,
    # 1/2 |x|^2 is bounded below: a dual-infeasibility certificate is a numerical artefact.
    "OSQP_DUAL_INFEASIBLE": Status.failed,
    "OSQP_DUAL_INFEASIBLE_INACCURATE": Status.failed,
    "OSQP_MAX_ITER_REACHED": Status.max_iterations,
    "OSQP_TIME_LIMIT_REACHED": Status.time_limit,
    "OSQP_NON_CVX": Status.failed,
    "OSQP_SIGINT": Status.failed,
    "OSQP_UNSOLVED": Status.failed,
}

SETTINGS = SolverSettings(
    tolerance=("eps_abs", "eps_rel"),
    max_iterations=("max_iter", 200000),
    time_limit="time_limit",
    fixed={"polishing": True},
    via={"cvxpy": {"eps_prim_inf": 1e-7, "eps_dual_inf": 1e-7}, "native": {"verbose": False}},
)


def status_of(info: Any) -> Status:
    """Our status for an OSQP result's ``info`` (its integer ``status_val``)."""
    import osqp

    return lookup_status(STATUS_MAP, osqp.SolverStatus(int(info.status_val)).name, "OSQP")
