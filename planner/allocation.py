"""Critical-contact-force allocation at one instant: the public API.

:func:`allocate` validates an :class:`~planner.models.AllocationRequest`, builds
its :class:`~planner.force_problem.ForceProblem`, solves it on a backend and
reports forces, f_cc (Eq. (19)), the internal force (Eq. (18)), residuals and,
when infeasible, a :class:`~planner.models.Diagnosis`.

The ideas live in their own modules, re-exported here for callers of
``planner.allocation``: the problem and its builder (:mod:`planner.force_problem`),
the solution (:mod:`planner.force_solution`), the 3 x 3 kernels
(:mod:`planner.kernels`) and the infeasibility diagnosis (:mod:`planner.diagnosis`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner import grasp
from planner.backends import get_backend
from planner.backends.base import Backend
from planner.diagnosis import diagnose
from planner.force_problem import ForceProblem, build_problem, residuals
from planner.force_solution import ForceSolution
from planner.friction_cone import pyramid_conservatism
from planner.kernels import cross_matrix, det3, gram, solve3
from planner.models import AllocationRequest, AllocationResult, SolverInfo, as_request
from planner.status import STATUS_DTYPE, Status

__all__ = [
    "STATUS_DTYPE",
    "ForceProblem",
    "ForceSolution",
    "allocate",
    "allocation_result",
    "build_problem",
    "cross_matrix",
    "det3",
    "diagnose",
    "gram",
    "problem_from_request",
    "residuals",
    "solve3",
]


def allocate(request: AllocationRequest | dict[str, Any], *, backend: str | None = None
             ) -> AllocationResult:
    """Allocate contact forces at one instant (POST /v1/allocations).

    Parameters
    ----------
    request : AllocationRequest or dict
        Contacts, load and options; a dict is validated into the model.
    backend : str, optional
        Backend name (default: the request's).

    Raises
    ------
    ProblemError
        Invalid request, naming the field.
    SolverNotFound
        Unknown backend.
    """
    req = as_request(AllocationRequest, request)
    name = backend or req.backend
    be = get_backend(name)
    problem = problem_from_request(req, be)
    sol = be.solve(problem, req.backend_options)
    return allocation_result(req, problem, sol, name)


def problem_from_request(req: AllocationRequest, be: Backend) -> ForceProblem:
    """Build the one-sample problem of an allocation request for backend ``be``.

    3D requests get the exact cone on conic backends and the inscribed pyramid on
    the others.
    """
    pts = np.asarray([c.point for c in req.contacts], dtype=float)[None]
    nrm = np.asarray([c.normal for c in req.contacts], dtype=float)[None]
    mu = np.asarray([c.friction_coefficient for c in req.contacts], dtype=float)
    d = pts.shape[2]
    moment = np.atleast_1d(np.asarray(req.moment, dtype=float))[None]
    ref = None if req.reference_point is None else np.asarray(req.reference_point, float)[None]
    fcc = None if req.critical_force is None else np.array([req.critical_force])
    cone = "exact" if (d == 2 or be.capabilities.socp) else "pyramid"
    return build_problem(pts, nrm, mu, np.asarray(req.force, float)[None], moment, ref, fcc,
                         req.min_normal_force, cone, req.backend_options.cone_facets)


def allocation_result(req: AllocationRequest, problem: ForceProblem, sol: ForceSolution,
                      name: str) -> AllocationResult:
    """Turn one solved sample into the response: forces, Eqs. (18)-(19), residuals, diagnosis."""
    d, l = problem.dim, problem.contacts
    status = Status(sol.status[0])
    x = sol.x[0]
    found = np.all(np.isfinite(x))
    forces = x.reshape(l, d) if found else np.zeros((l, d))
    nrm = np.asarray([c.normal for c in req.contacts], dtype=float)
    nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    fn = np.einsum("kd,kd->k", forces, nrm)
    angles = grasp.cone_angles(forces, nrm)  # Eq. (16)
    bal, viol = residuals(problem, forces.reshape(1, -1)) if found else (np.zeros(1), np.zeros(1))
    fcc = internal = None
    if l == 2 and found:
        pts = np.asarray([c.point for c in req.contacts], dtype=float)
        e = grasp.e12(pts[0], pts[1])
        fcc = float(grasp.critical_force(forces[0], forces[1], e))  # Eq. (19)
        internal = float(grasp.interaction_force(forces[0], forces[1], e))  # Eq. (18)
    diagnosis = None
    if not found or status.is_infeasible:
        diagnosis = diagnose(problem, 0)
    info = SolverInfo(
        backend=name, solver=sol.solver, solver_version=sol.solver_version,
        build_time_s=sol.build_time_s, solve_time_s=sol.solve_time_s,
        iterations=int(np.sum(sol.iterations)), max_balance_residual=float(bal.max()),
        max_cone_violation=float(viol.max()), statuses={status.value: 1},
    )
    return AllocationResult(
        friction_model=problem.cone,
        friction_conservatism=(pyramid_conservatism(problem.facets)
                               if problem.cone == "pyramid" and problem.facets else 0.0),
        status=status, forces=forces.tolist(), normal_forces=fn.tolist(),
        friction_angles=angles.tolist(), critical_force=fcc, internal_force=internal,
        balance_residual=float(bal[0]), cone_violation=float(viol[0]), diagnosis=diagnosis,
        solver=info,
    )
