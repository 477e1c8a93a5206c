"""ECOS's statuses and settings, one table each, used by every interface that drives ECOS.

Statuses are ECOS's documented exit flags (``info["exitFlag"]``, defined in
ECOS's ``include/ecos.h``; the Python package exports no constants): 0 optimal,
1 primal infeasible, 2 dual infeasible, the same plus ``ECOS_INACC_OFFSET`` = 10
when only the reduced accuracy was reached, -1 iteration limit, -2 numerical
problems, -3 left the cone, -4 interrupted, -7 fatal.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.backends.base import SolverSettings, lookup_status
from planner.status import Status

INACC_OFFSET = 10
# Smallest feastol/abstol/reltol passed, in units of the load (load_scale). Unscaled, ECOS
# stalled below 1e-8 ("close to optimal"). In load units, on the 200 feasible problems of
# bench/bench_agreement.py --seed 1, it stops "close to optimal" on 0 / 2 / 21 / 36 of them
# (cvxpy:ECOS) with the floor at 1e-9 / 1e-10 / 1e-11 / 1e-12; 1e-10 is the largest floor
# at which max_margin on 3D grasps of a few newtons meets balance below 1e-9 N.
FLOOR = 1e-10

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
    tolerance_floor=FLOOR,
    max_iterations=("max_iters", 200),
)


def load_scale(b: np.ndarray, h: np.ndarray) -> float:
    """Return the unit s = max(1, |b|, |h|) [N] in which ECOS solves one sample.

    A QP reaches ECOS as an SOCP with the epigraph t >= |x|^2 / 2 of its objective
    (through qpsolvers and through cvxpy alike), so t reaches 1e6 for kilonewton
    loads and ECOS stops with ``infeasible_inaccurate`` or numerical problems on
    feasible allocations (bench/bench_agreement.py). With x = s y, the balance and
    inequality rows b, h and the linear cost are divided by s (the cones are
    homogeneous, and s^2 (|y|^2 / 2 + q.y / s) has the same argmin), and the answer
    is s y.
    """
    return max(1.0, float(np.abs(b).max(initial=0.0)), float(np.abs(h).max(initial=0.0)))


def scaled_settings(settings: dict[str, Any], s: float) -> dict[str, Any]:
    """Return ECOS's options for a sample solved in units s of the load [N] (:func:`load_scale`).

    A residual e in load units is s e in newtons, so each of ECOS's tolerances
    (``feastol``, ``abstol``, ``reltol``; ECOS's documented defaults 1e-8) is divided
    by s, down to :data:`FLOOR`: the requested tolerance stays one in newtons.
    """
    out = dict(settings)
    for name in SETTINGS.tolerance:
        if name in out:
            out[name] = max(out[name] / s, FLOOR)
    return out


def status_of(info: Any) -> Status:
    """Our status for an ECOS ``info`` dict (its ``exitFlag``)."""
    return lookup_status(STATUS_MAP, int(info["exitFlag"]), "ECOS")
