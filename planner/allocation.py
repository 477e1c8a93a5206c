"""Critical-contact-force allocation, Section 3.1 and Eqs. (15)-(20).

Build, then solve: :func:`build_problem` turns contacts and a load into a plain
data problem (:class:`ForceProblem`), a backend solves it into a
:class:`ForceSolution`.

The problem, for l point contacts with forces f_k (the decision x = [f_1; ...; f_l]):

    minimise   1/2 sum_k |f_k|^2
    subject to sum_k f_k = f_r,  sum_k (p_k - c) x f_k = m_r         Eqs. (29)-(30)
               f_k in the friction cone of contact k                  Eqs. (15)-(16)
               f_k . n_k >= f_min                                     Eq. (15), margin
               f_1 . e12 >= f_cc^d,  -f_2 . e12 >= f_cc^d  (l = 2)    Eqs. (19), (33)-(34)

Why this objective is the paper's: split f = f_m + f_n into manipulation and
internal forces (Eq. (18)); the minimum-norm manipulation forces f_m = A^+ w
are orthogonal to the null space of the balance equations, which holds the
internal forces, so |f|^2 = |f_m|^2 + |f_n|^2. With f_m fixed by the load,
minimising |f| picks the smallest internal force that meets the bounds. For
two contacts the null space is the squeeze (e12, -e12) and one of the two
critical bounds is then active: min(f_1.e12, -f_2.e12) = f_cc^d, i.e. the
critical contact force of Eq. (19)-(20) equals its set-point (Eq. (37)) unless
a friction cone needs more squeeze, in which case f_cc > f_cc^d and the sample
says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planner.friction_cone import linear_cone_rows, tangent_basis
from planner.models import Status

STATUS_DTYPE = "<U24"  # fixed-width strings: vectorised comparisons, no Python objects
FEAS_TOL = 1e-7  # [N] residual accepted as satisfied when checking a solution


@dataclass
class ForceProblem:
    """A batch of N allocation problems of the same structure.

    minimise 1/2 |x|^2 s.t. A x = b, G x <= h, ||C_q x|| <= c_q . x (SOC, 3D exact cones).

    Shapes: A (N, m, n), b (N, m), G (N, p, n), h (N, p), C (N, Q, 2, n), c (N, Q, n).
    ``row_labels[i] = (contact, name)`` for each row of G; ``soc_labels`` likewise.
    """

    A: np.ndarray
    b: np.ndarray
    G: np.ndarray
    h: np.ndarray
    C: np.ndarray
    c: np.ndarray
    row_labels: list[tuple[int | None, str]]
    soc_labels: list[tuple[int, str]]
    dim: int
    contacts: int
    cone: str  # "linear-exact" (2D), "soc" (3D exact), "pyramid" (3D, k facets)
    facets: int | None = None
    infeasible_equalities: np.ndarray | None = None  # (N,) residual of an inconsistent A x = b
    degenerate: np.ndarray | None = None  # (N,) bool: balance rows lost rank (coincident contacts)

    @property
    def size(self) -> int:
        return self.A.shape[0]

    @property
    def n(self) -> int:
        return self.A.shape[2]

    @property
    def has_soc(self) -> bool:
        return self.C.shape[1] > 0

    def sample(self, i: int) -> ForceProblem:
        return self.subset(slice(i, i + 1))

    def subset(self, idx: np.ndarray | slice) -> ForceProblem:
        return ForceProblem(
            self.A[idx], self.b[idx], self.G[idx], self.h[idx], self.C[idx], self.c[idx],
            self.row_labels, self.soc_labels, self.dim, self.contacts, self.cone, self.facets,
            None if self.infeasible_equalities is None else self.infeasible_equalities[idx],
            None if self.degenerate is None else self.degenerate[idx],
        )


@dataclass
class ForceSolution:
    """What a backend returns for a :class:`ForceProblem` batch."""

    x: np.ndarray  # (N, n), NaN where no solution
    status: np.ndarray  # (N,) Status values as fixed-width strings (lists of Status are converted)
    iterations: np.ndarray  # (N,)
    build_time_s: float
    solve_time_s: float
    solver: str
    solver_version: str
    extras: dict = field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.status, np.ndarray):
            self.status = np.asarray([getattr(s, "value", s) for s in self.status])
        self.status = self.status.astype(STATUS_DTYPE, copy=False)

    def infeasible(self) -> np.ndarray:
        return np.isin(self.status, [Status.infeasible.value, Status.infeasible_inaccurate.value])


def det3(M: np.ndarray) -> np.ndarray:
    """Determinants of a stack of 3 x 3 matrices (..., 3, 3), by the triple product."""
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
    d, e, f = M[..., 1, 0], M[..., 1, 1], M[..., 1, 2]
    g, h, i = M[..., 2, 0], M[..., 2, 1], M[..., 2, 2]
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def gram(A: np.ndarray) -> np.ndarray:
    """A A^T for a stack of small matrices (N, m, n), entry by entry (faster than batched
    matmul for m, n <= 6)."""
    m = A.shape[1]
    G = np.empty((A.shape[0], m, m))
    for i in range(m):
        for j in range(i, m):
            G[:, i, j] = G[:, j, i] = np.einsum("nk,nk->n", A[:, i], A[:, j])
    return G


def solve3(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a stack of 3 x 3 systems M x = b by the adjugate, shapes (N, 3, 3), (N, 3)."""
    a, b_, c = M[:, 0, 0], M[:, 0, 1], M[:, 0, 2]
    d, e, f = M[:, 1, 0], M[:, 1, 1], M[:, 1, 2]
    g, h, i = M[:, 2, 0], M[:, 2, 1], M[:, 2, 2]
    A_, B_, C_ = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A_ + b_ * B_ + c * C_
    with np.errstate(divide="ignore", invalid="ignore"):  # singular: non-finite, caught later
        inv = np.stack([
            np.stack([A_, c * h - b_ * i, b_ * f - c * e], axis=1),
            np.stack([B_, a * i - c * g, c * d - a * f], axis=1),
            np.stack([C_, b_ * g - a * h, a * e - b_ * d], axis=1),
        ], axis=1) / det[:, None, None]
        return np.einsum("nij,nj->ni", inv, b)


def cross_matrix(r: np.ndarray) -> np.ndarray:
    """Rows mapping a force to its moment r x f: (..., 1, 2) in 2D, (..., 3, 3) in 3D."""
    if r.shape[-1] == 2:
        return np.stack([-r[..., 1], r[..., 0]], axis=-1)[..., None, :]
    z = np.zeros(r.shape[:-1])
    return np.stack(
        [
            np.stack([z, -r[..., 2], r[..., 1]], axis=-1),
            np.stack([r[..., 2], z, -r[..., 0]], axis=-1),
            np.stack([-r[..., 1], r[..., 0], z], axis=-1),
        ],
        axis=-2,
    )


def build_problem(
    points: np.ndarray,
    normals: np.ndarray,
    mu: np.ndarray,
    force: np.ndarray,
    moment: np.ndarray,
    reference: np.ndarray | None = None,
    critical_force: np.ndarray | None = None,
    min_normal_force: float = 0.0,
    cone: str = "exact",
    facets: int = 8,
) -> ForceProblem:
    """Build the allocation problem for N samples of l contacts in d = 2 or 3 dimensions.

    Parameters
    ----------
    points, normals: (N, l, d) contact points [m] and inward normals (normalised here).
    mu: (l,) or (N, l) friction coefficients [-].
    force: (N, d) resultant f_r [N]; moment: (N, 1) in 2D or (N, 3) in 3D, m_r [N m].
    reference: (N, d) point the moment is taken about [m] (default origin).
    critical_force: (N,) f_cc^d [N] (two contacts only) or None.
    min_normal_force: lower bound on each f_k . n_k [N].
    cone: "exact" (2D edges / 3D SOC) or "pyramid" (3D inscribed pyramid, ``facets`` facets).
    """
    points = np.asarray(points, dtype=float)
    N, l, d = points.shape
    nrm = np.asarray(normals, dtype=float)
    nrm = nrm / np.linalg.norm(nrm, axis=-1, keepdims=True)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (N, l))
    ref = np.zeros((N, d)) if reference is None else np.asarray(reference, dtype=float)
    n_var = l * d
    # Equalities, Eqs. (29)-(30).
    moment_rows = cross_matrix(points - ref[:, None, :])  # (N, l, 1|3, d)
    n_mom = moment_rows.shape[2]
    A = np.zeros((N, d + n_mom, n_var))
    for k in range(l):
        A[:, np.arange(d), k * d + np.arange(d)] = 1.0  # sum_k f_k = f_r, Eq. (29)
        A[:, d:, k * d:(k + 1) * d] = moment_rows[:, k]  # sum_k r_k x f_k = m_r, Eq. (30)
    b = np.concatenate([np.asarray(force, float), np.asarray(moment, float).reshape(N, -1)], axis=1)
    A, b, bad, degenerate = _reduce_equalities(A, b)

    use_soc = d == 3 and cone == "exact"
    unilateral = min_normal_force > 0 or d == 3
    if critical_force is not None and l != 2:
        raise ValueError("critical_force needs exactly two contacts")
    if not use_soc:
        cone_rows, names = linear_cone_rows(nrm, mu, facets)  # (N, l, r, d)
    else:
        cone_rows, names = np.zeros((N, l, 0, d)), []
    r = len(names)
    p = l * r + (l if unilateral else 0) + (2 if critical_force is not None else 0)
    G = np.zeros((N, p, n_var))
    h = np.zeros((N, p))
    labels: list[tuple[int | None, str]] = []
    row = 0
    for k in range(l):  # Eq. (16): friction edges / facets of contact k
        G[:, row:row + r, k * d:(k + 1) * d] = cone_rows[:, k]
        labels += [(k, name) for name in names]
        row += r
    if unilateral:  # Eq. (15) with a margin: -n_k . f_k <= -f_min
        for k in range(l):
            G[:, row, k * d:(k + 1) * d] = -nrm[:, k]
            h[:, row] = -float(min_normal_force)
            labels.append((k, "unilateral (15)"))
            row += 1
    if critical_force is not None:
        e12 = points[:, 1] - points[:, 0]
        dist = np.linalg.norm(e12, axis=1, keepdims=True)
        if not np.all(np.isfinite(dist) & (dist > 1e-12)):
            from planner.errors import ProblemError

            raise ProblemError("contacts", "the two contacts coincide, so e12 is undefined")
        e12 = e12 / dist
        fcc = np.broadcast_to(np.asarray(critical_force, dtype=float), (N,))
        G[:, row, :d] = -e12  # f_1 . e12 >= f_cc^d, Eq. (33)
        G[:, row + 1, d:] = e12  # -f_2 . e12 >= f_cc^d, Eq. (34) with the sign of Eq. (19)
        h[:, row] = h[:, row + 1] = -fcc
        labels += [(0, "critical force f1.e12 >= f_cc (33)"),
                   (1, "critical force -f2.e12 >= f_cc (34)")]
    if use_soc:
        T = tangent_basis(nrm)  # (N, l, 2, 3)
        C = np.zeros((N, l, 2, n_var))
        c = np.zeros((N, l, n_var))
        for k in range(l):
            C[:, k, :, k * d:(k + 1) * d] = T[:, k]
            c[:, k, k * d:(k + 1) * d] = mu[:, k, None] * nrm[:, k]
        soc_labels = [(k, "friction cone (16)") for k in range(l)]
        kind = "soc"
    else:
        C = np.zeros((N, 0, 2, n_var))
        c = np.zeros((N, 0, n_var))
        soc_labels = []
        kind = "linear-exact" if d == 2 else "pyramid"
    if degenerate is not None:
        # A trivially feasible placeholder (x = 0) keeps the batch's shape; the sample is
        # reported infeasible with its own diagnosis and its answer discarded.
        A[degenerate] = np.eye(A.shape[1], n_var)
        b[degenerate] = 0.0
        G[degenerate] = 0.0
        h[degenerate] = 1.0
        C[degenerate] = 0.0
        c[degenerate] = 0.0
    return ForceProblem(A, b, G, h, C, c, labels, soc_labels, d, l, kind,
                        facets if kind == "pyramid" else None, bad, degenerate)


def _reduce_equalities(A, b, tol=1e-10):
    """Drop dependent balance rows (two contacts in 3D cannot make a moment about e12).

    The structural rank r is the largest rank in the batch (3 for planar pairs, 5 for
    spatial pairs, 6 for three or more spatial contacts); every sample is projected on
    its own r leading left singular vectors. A sample whose own rank is below r (its
    contacts coincide, Figure 5(b)) is *degenerate*: it is flagged, never allowed to
    change the equations of the others. Returns A, b, the residual of inconsistent
    samples (or None) and the degenerate mask (or None).
    """
    gram_ = gram(A)
    # Cheap screen: det(G) / prod(diag G) lies in [0, 1] (Hadamard) and is far from 0
    # for a full-row-rank A (the usual case).
    det = det3(gram_) if gram_.shape[1] == 3 else np.linalg.det(gram_)
    if np.all(det > 1e-12 * np.prod(np.diagonal(gram_, axis1=1, axis2=2), axis=1)):
        return A, b, None, None
    U, S, Vt = np.linalg.svd(A, full_matrices=False)
    rank = (S > tol * S[:, :1]).sum(axis=1)
    r = int(rank.max())
    degenerate = rank < r
    Ur = U[:, :, :r]
    proj = np.einsum("nmr,nm->nr", Ur, b)
    resid = np.linalg.norm(b - np.einsum("nmr,nr->nm", Ur, proj), axis=1)
    inconsistent = np.where(resid > 1e-9 * (1 + np.linalg.norm(b, axis=1)), resid, 0.0)
    inconsistent[degenerate] = 0.0
    if r == A.shape[1]:
        return A, b, None, degenerate if degenerate.any() else None
    A_red = np.einsum("nmr,nmk->nrk", Ur, A)
    return A_red, proj, inconsistent, degenerate if degenerate.any() else None


# ----------------------------------------------------------------------------- checks


def residuals(problem: ForceProblem, x: np.ndarray):
    """Balance residual |A x - b| and the largest violation of the cone and bound rows."""
    bal = np.linalg.norm(np.einsum("nmk,nk->nm", problem.A, x) - problem.b, axis=1)
    viol = np.zeros(len(x))
    if problem.G.shape[1]:
        viol = np.maximum(viol, (np.einsum("npk,nk->np", problem.G, x) - problem.h).max(axis=1))
    if problem.has_soc:
        lhs = np.linalg.norm(np.einsum("nqik,nk->nqi", problem.C, x), axis=2)
        rhs = np.einsum("nqk,nk->nq", problem.c, x)
        viol = np.maximum(viol, (lhs - rhs).max(axis=1))
    if problem.infeasible_equalities is not None:
        bal = bal + problem.infeasible_equalities
    return bal, np.maximum(viol, 0.0)


def diagnose(problem: ForceProblem, i: int = 0):
    """Which contact and constraint bind, and by how much, for an infeasible sample.

    Solves the elastic problem: minimise the total slack s >= 0 added to every
    bound row and cone, subject to exact balance (an L1 phase-one problem, on
    Clarabel through cvxpy). The row with the largest slack is the binding one.
    Returns (contact, constraint, violation) or None if the sample is feasible.
    """
    import cvxpy as cp

    from planner.models import Diagnosis

    if problem.degenerate is not None and problem.degenerate[i]:
        return Diagnosis(
            contact=None, constraint="wrench balance (29)-(30)", violation=0.0,
            message=(
                "degenerate contact geometry: the balance equations lose rank here (the "
                "contacts coincide, as in Figure 5(b)), so no force allocation is defined"
            ),
        )
    if problem.infeasible_equalities is not None and problem.infeasible_equalities[i] > 0:
        v = float(problem.infeasible_equalities[i])
        return Diagnosis(
            contact=None, constraint="wrench balance (29)-(30)", violation=v,
            message=(
                "point contacts cannot balance this wrench: its moment about the line "
                f"through the contacts is off by {v:.3g} (N, N m)"
            ),
        )
    x = cp.Variable(problem.n)
    cons = [problem.A[i] @ x == problem.b[i]]
    slack_rows = cp.Variable(problem.G.shape[1], nonneg=True) if problem.G.shape[1] else None
    slack_soc = cp.Variable(problem.C.shape[1], nonneg=True) if problem.has_soc else None
    objective = 0
    if slack_rows is not None:
        cons.append(problem.G[i] @ x <= problem.h[i] + slack_rows)
        objective = objective + cp.sum(slack_rows)
    if slack_soc is not None:
        for q in range(problem.C.shape[1]):
            cons.append(cp.norm(problem.C[i, q] @ x) <= problem.c[i, q] @ x + slack_soc[q])
        objective = objective + cp.sum(slack_soc)
    prob = cp.Problem(cp.Minimize(objective + 1e-9 * cp.sum_squares(x)), cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.SolverError:
        return None
    if x.value is None:
        return None
    label, amount = None, 0.0
    if slack_rows is not None and slack_rows.value.size:
        j = int(np.argmax(slack_rows.value))
        label, amount = problem.row_labels[j], float(slack_rows.value[j])
    if slack_soc is not None:
        q = int(np.argmax(slack_soc.value))
        if slack_soc.value[q] > amount:
            label, amount = problem.soc_labels[q], float(slack_soc.value[q])
    if amount <= 1e-7 or label is None:
        return None
    contact, name = label
    return Diagnosis(
        contact=contact, constraint=name, violation=amount,
        message=(
            f"infeasible: at contact {contact} the constraint '{name}' cannot be met; "
            f"the least total violation leaves it short by {amount:.4g} N"
        ),
    )


# ----------------------------------------------------------------------------- single instant


def allocate(request, *, backend: str | None = None):
    """Allocate contact forces at one instant (POST /v1/allocations)."""
    from planner.backends import get_backend
    from planner.models import AllocationRequest, as_request

    req = as_request(AllocationRequest, request)
    name = backend or req.backend
    be = get_backend(name)
    problem = problem_from_request(req, be)
    sol = be.solve(problem, req.backend_options)
    return allocation_result(req, problem, sol, name)


def problem_from_request(req, be) -> ForceProblem:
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


def allocation_result(req, problem: ForceProblem, sol: ForceSolution, name: str):
    from planner.models import AllocationResult, SolverInfo

    d, l = problem.dim, problem.contacts
    status = Status(sol.status[0])
    x = sol.x[0]
    found = np.all(np.isfinite(x))
    forces = x.reshape(l, d) if found else np.zeros((l, d))
    nrm = np.asarray([c.normal for c in req.contacts], dtype=float)
    nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    fn = np.einsum("kd,kd->k", forces, nrm)
    ft = np.linalg.norm(forces - fn[:, None] * nrm, axis=1)
    angles = np.arctan2(ft, fn)
    bal, viol = residuals(problem, forces.reshape(1, -1)) if found else (np.zeros(1), np.zeros(1))
    fcc = internal = None
    if l == 2 and found:
        pts = np.asarray([c.point for c in req.contacts], dtype=float)
        e12 = (pts[1] - pts[0]) / np.linalg.norm(pts[1] - pts[0])
        a1, a2 = forces[0] @ e12, -forces[1] @ e12
        fcc = float(min(a1, a2))  # Eq. (19)
        internal = float((forces[0] - forces[1]) @ e12)  # Eq. (18)
    diagnosis = None
    if not found or status.is_infeasible:
        diagnosis = diagnose(problem, 0)
    info = SolverInfo(
        backend=name, solver=sol.solver, solver_version=sol.solver_version,
        build_time_s=sol.build_time_s, solve_time_s=sol.solve_time_s,
        iterations=int(np.sum(sol.iterations)), max_balance_residual=float(bal.max()),
        max_cone_violation=float(viol.max()), statuses={status.value: 1},
    )
    from planner.friction_cone import pyramid_conservatism

    return AllocationResult(
        friction_model=problem.cone,
        friction_conservatism=pyramid_conservatism(problem.facets) if problem.cone == "pyramid" else 0.0,
        status=status, forces=forces.tolist(), normal_forces=fn.tolist(),
        friction_angles=angles.tolist(), critical_force=fcc, internal_force=internal,
        balance_residual=float(bal[0]), cone_violation=float(viol[0]), diagnosis=diagnosis,
        solver=info,
    )
