"""SCS's statuses and settings, one table each, used by every interface that drives SCS.

Statuses are SCS's documented exit flags (``info["status_val"]``,
https://www.cvxgrp.org/scs/api/exit_flags.html), the integer constants the ``scs``
module exports (``scs.SOLVED``, ...), keyed by name. SCS reports an iteration
limit as ``SOLVED_INACCURATE``.
"""

from __future__ import annotations

from typing import Any

from planner.backends.base import SolverSettings, lookup_status
from planner.status import Status

STATUS_MAP: dict[str, Status] = {
    "SOLVED": Status.optimal,
    "SOLVED_INACCURATE": Status.inaccurate,
    "UNFINISHED": Status.failed,
    "UNBOUNDED": Status.failed,  # 1/2 |x|^2 is bounded below: a numerical artefact
    "INFEASIBLE": Status.infeasible,
    "INDETERMINATE": Status.numerical_error,
    "SIGINT": Status.failed,
    "FAILED": Status.failed,
    "UNBOUNDED_INACCURATE": Status.failed,
    "INFEASIBLE_INACCURATE": Status.infeasible_inaccurate,
}

SETTINGS = SolverSettings(
    tolerance=("eps_abs", "eps_rel"),
    max_iterations=("max_iters", 500000),
    time_limit="time_limit_secs",
    via={"cvxpy": {"eps_infeas": 1e-9}},
)


def status_name(status_val: int) -> str:
    """Return the name of an SCS exit flag, from the constants of the ``scs`` module."""
    import scs

    names = {getattr(scs, name): name for name in STATUS_MAP}
    return names[int(status_val)]


def status_of(info: Any) -> Status:
    """Our status for an SCS ``info`` dict (its ``status_val``)."""
    return lookup_status(STATUS_MAP, status_name(info["status_val"]), "SCS")
