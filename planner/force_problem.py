"""The force-allocation problem and its builder, Section 3.1 and Eqs. (15)-(20), (29)-(30).

Build, then solve: :func:`build_problem` turns contacts and a load into a plain
data problem (:class:`ForceProblem`), a backend (:mod:`planner.backends`) solves it
into a :class:`~planner.force_solution.ForceSolution`; :func:`residuals` checks an
answer against the problem.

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

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from planner.errors import ProblemError
from planner.friction_cone import linear_cone_rows, tangent_basis
from planner.kernels import cross_matrix, det3, gram


@dataclass
class ForceProblem:
    """A batch of N allocation problems of the same structure.

    minimise 1/2 |x|^2 + q . x  s.t.  A x = b, G x <= h, ||C_q x|| <= c_q . x (SOC, 3D
    exact cones). The allocation itself has q = 0 (``q is None``); the elastic problem of
    :mod:`planner.diagnosis` prices its slacks through q.

    Shapes: A (N, m, n), b (N, m), G (N, p, n), h (N, p), C (N, Q, 2, n), c (N, Q, n),
    q (N, n). ``row_labels[i] = (contact, name)`` for each row of G; ``soc_labels`` likewise.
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
    q: np.ndarray | None = None  # (N, n) linear cost; None is zero
    # The geometry the rows came from, for the objectives of planner.objectives:
    points: np.ndarray | None = None  # (N, l, d) contact points [m]
    normals: np.ndarray | None = None  # (N, l, d) unit inward normals
    mu: np.ndarray | None = None  # (N, l) friction coefficients mu [-], Eq. (16)

    @property
    def size(self) -> int:
        """Number of samples N."""
        return self.A.shape[0]

    @property
    def n(self) -> int:
        """Number of decision variables n = l d."""
        return self.A.shape[2]

    @property
    def has_soc(self) -> bool:
        """Whether the problem has second-order cones (3D exact friction cones)."""
        return self.C.shape[1] > 0

    def sample(self, i: int) -> ForceProblem:
        """Return sample i as a batch of one."""
        return self.subset(slice(i, i + 1))

    def subset(self, idx: np.ndarray | slice) -> ForceProblem:
        """Return the samples ``idx`` as a batch of the same structure."""
        return ForceProblem(
            self.A[idx], self.b[idx], self.G[idx], self.h[idx], self.C[idx], self.c[idx],
            self.row_labels, self.soc_labels, self.dim, self.contacts, self.cone, self.facets,
            None if self.infeasible_equalities is None else self.infeasible_equalities[idx],
            None if self.degenerate is None else self.degenerate[idx],
            None if self.q is None else self.q[idx],
            *(None if a is None else a[idx] for a in (self.points, self.normals, self.mu)),
        )

    def with_friction(self, mu: np.ndarray) -> ForceProblem:
        """Return the problem with the friction coefficients of Eq. (16) replaced by ``mu``.

        Only the cone rows change (the edges or facets of G, the c_q of the second-order
        cones); balance, unilateral and critical-force rows stay. Used by the
        ``max_margin`` objective to shrink every cone by an angle.

        Parameters
        ----------
        mu : numpy.ndarray
            (N, l) new friction coefficients [-], positive.
        """
        if self.normals is None or self.mu is None:
            raise ProblemError("objective", "the problem carries no contact geometry")
        _, l, d = self.normals.shape
        G, c = self.G.copy(), self.c.copy()
        if self.has_soc:  # ||T f_k|| <= mu_k n_k . f_k, Eq. (16)
            for k in range(l):
                c[:, k, k * d:(k + 1) * d] = mu[:, k, None] * self.normals[:, k]
        else:  # the first l r rows of G are the edges / facets of Eq. (16)
            rows, names = linear_cone_rows(self.normals, mu, self.facets or 8)
            r = len(names)
            for k in range(l):
                G[:, k * r:(k + 1) * r, k * d:(k + 1) * d] = rows[:, k]
        if self.degenerate is not None:  # keep their trivially feasible placeholders
            G[self.degenerate] = self.G[self.degenerate]
            c[self.degenerate] = self.c[self.degenerate]
        out = self.subset(slice(None))
        out.G, out.c, out.mu = G, c, np.asarray(mu, dtype=float)
        return out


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
    points, normals : numpy.ndarray
        (N, l, d) contact points [m] and inward normals (normalised here).
    mu : numpy.ndarray
        (l,) or (N, l) friction coefficients mu [-], Eq. (16).
    force : numpy.ndarray
        (N, d) resultant f_r [N], Eq. (29).
    moment : numpy.ndarray
        (N, 1) in 2D or (N, 3) in 3D, m_r [N m], Eq. (30).
    reference : numpy.ndarray, optional
        (N, d) point the moment is taken about [m] (default origin).
    critical_force : numpy.ndarray, optional
        (N,) f_cc^d [N] (two contacts only), Eqs. (19), (33)-(34).
    min_normal_force : float
        Lower bound on each f_k . n_k [N], Eq. (15) with a margin.
    cone : str
        "exact" (2D edges / 3D SOC) or "pyramid" (3D inscribed pyramid, ``facets`` facets).
    facets : int
        Facets of the pyramid.

    Returns
    -------
    ForceProblem

    Raises
    ------
    ProblemError
        Inconsistent shapes, a zero normal, non-finite data, or a critical force with
        other than two contacts.
    """
    points, nrm, mu, force, moment, ref = _checked(points, normals, mu, force, moment, reference)
    N, l, d = points.shape
    nrm = nrm / np.linalg.norm(nrm, axis=-1, keepdims=True)
    n_var = l * d
    # Equalities, Eqs. (29)-(30).
    moment_rows = cross_matrix(points - ref[:, None, :])  # (N, l, 1|3, d)
    n_mom = moment_rows.shape[2]
    A = np.zeros((N, d + n_mom, n_var))
    for k in range(l):
        A[:, np.arange(d), k * d + np.arange(d)] = 1.0  # sum_k f_k = f_r, Eq. (29)
        A[:, d:, k * d:(k + 1) * d] = moment_rows[:, k]  # sum_k r_k x f_k = m_r, Eq. (30)
    b = np.concatenate([force, moment], axis=1)
    A, b, bad, degenerate = _reduce_equalities(A, b)

    use_soc = d == 3 and cone == "exact"
    unilateral = min_normal_force > 0 or d == 3
    if critical_force is not None and l != 2:
        raise ProblemError("critical_force", "defined for exactly two contacts (Eq. 19)")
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
                        facets if kind == "pyramid" else None, bad, degenerate,
                        points=points, normals=nrm, mu=mu)


def _reduce_equalities(
    A: np.ndarray, b: np.ndarray, tol: float = 1e-10
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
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
    U, S, _ = np.linalg.svd(A, full_matrices=False)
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



def residuals(problem: ForceProblem, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Balance residual and the largest violation of the cone and bound rows.

    Parameters
    ----------
    problem : ForceProblem
    x : numpy.ndarray
        (N, n) stacked forces [N].

    Returns
    -------
    (balance, violation) : tuple of numpy.ndarray
        (N,) |A x - b| [N, N m] (plus the residual of inconsistent balance rows,
        Eqs. (29)-(30)) and (N,) max(0, largest of G x - h and ||C_q x|| - c_q . x) [N],
        Eqs. (15)-(16), (33)-(34).
    """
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


def _checked(points: ArrayLike, normals: ArrayLike, mu: ArrayLike, force: ArrayLike,
             moment: ArrayLike, reference: ArrayLike | None) -> tuple[np.ndarray, ...]:
    """Arrays of the builder's inputs, with their shapes and finiteness checked."""
    points = np.asarray(points, dtype=float)
    if points.ndim != 3 or points.shape[2] not in (2, 3) or points.shape[1] < 1:
        raise ProblemError("points", f"must have shape (N, l, 2 or 3), got {points.shape}")
    N, l, d = points.shape
    fields = {"points": points}
    fields["normals"] = np.asarray(normals, dtype=float)
    if fields["normals"].shape != points.shape:
        raise ProblemError("normals", f"must have the shape of points {points.shape}, "
                                      f"got {fields['normals'].shape}")
    try:
        fields["mu"] = np.broadcast_to(np.asarray(mu, dtype=float), (N, l))
        fields["force"] = np.broadcast_to(np.asarray(force, dtype=float), (N, d))
        m = np.asarray(moment, dtype=float).reshape(N, -1)
        fields["reference"] = (np.zeros((N, d)) if reference is None
                               else np.broadcast_to(np.asarray(reference, dtype=float), (N, d)))
    except ValueError as exc:
        raise ProblemError("", f"inputs do not match {N} samples of {l} contacts in {d}D: {exc}"
                           ) from None
    if m.shape[1] != (1 if d == 2 else 3):
        raise ProblemError("moment", f"needs {1 if d == 2 else 3} component(s) in {d}D")
    fields["moment"] = m
    for name, arr in fields.items():
        if not np.all(np.isfinite(arr)):
            raise ProblemError(name, "must be finite")
    if np.any(np.linalg.norm(fields["normals"], axis=-1) == 0.0):
        raise ProblemError("normals", "must not be zero")
    if np.any(fields["mu"] < 0.0):
        raise ProblemError("mu", "friction coefficients must not be negative")
    return (points, fields["normals"], fields["mu"], fields["force"], fields["moment"],
            fields["reference"])
