"""ECOS's statuses and settings, one table each, used by every interface that drives ECOS.

Statuses are ECOS's documented exit flags (``info["exitFlag"]``, defined in
ECOS's ``include/ecos.h``; the Python package exports no constants): 0 optimal,
1 primal infeasible, 2 dual infeasible, the same plus ``ECOS_INACC_OFFSET`` = 10
when only the reduced accuracy was reached, -1 iteration limit, -2 numerical
problems, -3 left the cone, -4 interrupted, -7 fatal.
"""

from __future__ import annotations

from typing import Any

from planner.backends.base import SolverSettings, lookup_status
from planner.status import Status

INACC_OFFSET = 10

STATUS_MAP: dict[int, Status] = {
    0: Status.optimal,  # ECOS_OPTIMAL
    1: Status.infeasible,  # ECOS_PINF
    2: Status.failed,  # ECOS_DINF: 1/2 |x|^2 is bounded below, a numerical artefact
    0 + INACC_OFFSET: Status.inaccurate,  # "Close to optimal solution found"
    1 + INACC_OFFSET: Status.infeasible_inaccurate,
    2 + INACC_OFFSET: Status.failed,
    -1: Status.max_iterations,  # ECOS_MAXIT
    -2: Status.numerical_error,  # ECOS_NUMERICS
    -3: Status.numerical_error,  # ECOS_OUTCONE
    -4: Status.failed,  # ECOS_SIGINT
    -7: Status.failed,  # ECOS_FATAL
}

SETTINGS = SolverSettings(
    tolerance=("abstol", "reltol", "feastol"),
    tolerance_floor=1e-8,  # ECOS stalls below 1e-8 ("close to optimal")
    max_iterations=("max_iters", 200),
)


def status_of(info: Any) -> Status:
    """Our status for an ECOS ``info`` dict (its ``exitFlag``)."""
    return lookup_status(STATUS_MAP, int(info["exitFlag"]), "ECOS")
