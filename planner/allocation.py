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

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from planner import grasp, objectives
from planner.backends import default_backend, get_backend
from planner.backends.base import Backend
from planner.diagnosis import diagnose
from planner.errors import ProblemError
from planner.force_problem import ForceProblem, build_problem, residuals
from planner.force_solution import ForceSolution
from planner.friction_cone import pyramid_conservatism
from planner.kernels import cross_matrix, det3, gram, solve3
from planner.models import (
    AllocationRequest,
    AllocationResult,
    BackendOptions,
    Diagnosis,
    Objective,
    SolverInfo,
    as_request,
)
from planner.status import STATUS_DTYPE, Status

__all__ = [
    "STATUS_DTYPE",
    "Allocation",
    "ForceProblem",
    "ForceSolution",
    "allocate",
    "allocate_arrays",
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
    objectives.check_supported(be, req.objective)
    problem = problem_from_request(req, be)
    sol = objectives.solve(be, problem, req.objective, req.backend_options)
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


@dataclass
class Allocation:
    """Forces at one instant from :func:`allocate_arrays` (``planner.allocate`` on arrays).

    Attributes
    ----------
    forces : numpy.ndarray
        (l, d) force of each contact on the object [N]; zeros when none was found.
    normal_forces : numpy.ndarray
        (l,) f_k . n_k [N], Eq. (15).
    friction_angles : numpy.ndarray
        (l,) angle alpha_k between f_k and n_k [rad].
    margins : numpy.ndarray
        (l,) friction margins atan(mu_k) - alpha_k [rad] (negative: outside the cone).
    status : Status
        The backend's status.
    balance_residual : float
        |A f - w| of Eqs. (29)-(30) [N, N m].
    cone_violation : float
        Largest violation of the cone and bound rows [N].
    objective : str
        The objective solved (:mod:`planner.objectives`).
    backend : str
        The backend that solved it.
    friction_model : str
        ``linear-exact`` (2D), ``soc`` (3D exact) or ``pyramid`` (3D, QP-only backends).
    diagnosis : Diagnosis or None
        Binding contact and constraint when infeasible.
    solution : ForceSolution
        The backend's raw answer (times, iterations, extras).
    """

    forces: np.ndarray
    normal_forces: np.ndarray
    friction_angles: np.ndarray
    margins: np.ndarray
    status: Status
    balance_residual: float
    cone_violation: float
    objective: str
    backend: str
    friction_model: str
    diagnosis: Diagnosis | None = None
    solution: ForceSolution | None = field(default=None, repr=False)

    @property
    def min_margin(self) -> float:
        """The smallest friction margin over the contacts [rad]."""
        return float(self.margins.min())


def allocate_arrays(
    points: ArrayLike,
    normals: ArrayLike,
    mu: ArrayLike,
    force: ArrayLike,
    moment: ArrayLike = 0.0,
    *,
    objective: Objective | str = "min_norm",
    backend: str | None = None,
    reference_point: ArrayLike | None = None,
    critical_force: float | None = None,
    min_normal_force: float = 0.0,
    weights: ArrayLike | None = None,
    target_forces: ArrayLike | None = None,
    internal_force: float | None = None,
    max_normal_force: float | None = None,
    options: BackendOptions | dict[str, Any] | None = None,
) -> Allocation:
    """Allocate contact forces at one instant from numpy arrays, as ``qpsolvers.solve_qp`` does.

    Parameters
    ----------
    points, normals : array_like
        (l, d) contact points [m] and inward normals (normalised here), d = 2 or 3, l >= 2.
    mu : array_like
        Friction coefficient mu [-] of Eq. (16): one value or one per contact.
    force : array_like
        (d,) resultant f_r the contacts supply, Eq. (29) [N].
    moment : array_like
        Resultant moment m_r about ``reference_point``, Eq. (30): a scalar in 2D, (3,) in
        3D [N m].
    objective : str or Objective
        ``min_norm``, ``max_margin`` or ``weighted`` (:mod:`planner.objectives`).
    backend : str, optional
        Backend name; default the first installed one that can solve the problem
        (``closed-form`` for planar pairs, else ``cvxpy:CLARABEL``).
    reference_point : array_like, optional
        (d,) point the moment is taken about [m] (default the origin).
    critical_force : float, optional
        f_cc^d of Eq. (19) [N], two contacts only.
    min_normal_force : float
        Lower bound on every f_k . n_k [N].
    weights, target_forces, internal_force
        Options of the ``weighted`` objective: w_k (l,), f_k^0 (l, d) [N], or f_I^d [N]
        of Eq. (18) with two contacts.
    max_normal_force : float, optional
        Option of ``max_margin``: upper bound on every f_k . n_k [N].
    options : BackendOptions or dict, optional
        Tolerance, limits and pyramid facets.

    Returns
    -------
    Allocation

    Raises
    ------
    ProblemError
        Bad input, naming the argument; :class:`~planner.objectives.UnsupportedObjective`
        when the backend does not take the objective.
    SolverNotFound
        Unknown backend.

    Examples
    --------
    >>> import numpy as np, planner
    >>> a = planner.allocate([[-0.1, 0.0], [0.1, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], 0.5,
    ...                      [0.0, 4.2], 0.0, objective="max_margin", max_normal_force=20.0)
    >>> a.status.value, a.forces.round(3).tolist()
    ('optimal', [[20.0, 2.1], [-20.0, 2.1]])
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise ProblemError("points", f"must have shape (l, 2 or 3), got {pts.shape}")
    l, d = pts.shape
    if l < 2:
        raise ProblemError("points", f"needs at least two contacts, got {l}")
    if isinstance(objective, str):
        obj = objectives.as_objective(objective)
        extra = {k: v for k, v in (("weights", weights), ("target_forces", target_forces),
                                   ("internal_force", internal_force),
                                   ("max_normal_force", max_normal_force)) if v is not None}
        if extra:
            obj = as_request(Objective, {"kind": obj.kind, **{
                k: np.asarray(v, dtype=float).tolist() for k, v in extra.items()}})
    else:
        obj = objective
    opts = as_request(BackendOptions, options or {})
    name = backend or default_backend(d, l, obj.kind)
    be = get_backend(name)
    reason = be.supports(d, l, obj.kind)
    if reason is not None and obj.kind in be.capabilities.objectives:
        raise ProblemError("backend", reason)
    objectives.check_supported(be, obj)
    mom = np.atleast_1d(np.asarray(moment, dtype=float))
    ref = None if reference_point is None else np.asarray(reference_point, dtype=float)[None]
    fcc = None if critical_force is None else np.array([float(critical_force)])
    cone = "exact" if (d == 2 or be.capabilities.socp) else "pyramid"
    problem = build_problem(pts[None], np.asarray(normals, dtype=float)[None],
                            np.broadcast_to(np.asarray(mu, dtype=float), (l,)),
                            np.asarray(force, dtype=float)[None], mom[None], ref, fcc,
                            float(min_normal_force), cone, opts.cone_facets)
    sol = objectives.solve(be, problem, obj, opts)
    x = sol.x[0]
    found = bool(np.all(np.isfinite(x)))
    forces = x.reshape(l, d) if found else np.zeros((l, d))
    assert problem.normals is not None
    nrm = problem.normals[0]
    fn = np.einsum("kd,kd->k", forces, nrm)
    angles = grasp.cone_angles(forces, nrm)  # Eq. (16)
    bal, viol = residuals(problem, forces.reshape(1, -1)) if found else (np.zeros(1), np.zeros(1))
    status = Status(sol.status[0])
    diagnosis = diagnose(problem, 0) if (not found or status.is_infeasible) else None
    return Allocation(
        forces=forces, normal_forces=fn, friction_angles=angles,
        margins=np.arctan(problem.mu[0]) - angles if problem.mu is not None else angles * 0,
        status=status, balance_residual=float(bal[0]), cone_violation=float(viol[0]),
        objective=obj.kind, backend=name, friction_model=problem.cone, diagnosis=diagnosis,
        solution=sol,
    )
