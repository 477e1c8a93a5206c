"""Why an allocation is infeasible: the binding contact and constraint, and by how much.

The diagnosis solves the *elastic* problem of a sample: every bound row and cone
of :class:`~planner.force_problem.ForceProblem` gets a slack s >= 0, balance
(Eqs. (29)-(30)) stays exact, and the total slack is minimised (an L1 phase one):

    minimise   w sum(s) + 1/2 (|x|^2 + |s|^2)
    subject to A x = b,  G x <= h + s_G,  ||C_q x|| <= c_q . x + s_q,  s >= 0.

It is an ordinary allocation problem with a linear cost (``q``), so any backend of
the registry that takes second-order cones solves it; none is named here. The
weight w = 1e6 (1 + |b| + |h|) makes the quadratic term a regulariser: it moves
the slacks by about 1e-6 of the load. The row with the largest slack binds.
"""

from __future__ import annotations

import numpy as np

from planner.backends import available_backends, get_backend
from planner.backends.base import Backend
from planner.errors import ProblemError, SolverError
from planner.force_problem import ForceProblem
from planner.models import Diagnosis

ELASTIC_WEIGHT = 1e6  # price of a newton of slack relative to the regulariser, per unit load
SLACK_TOL = 1e-7  # [N] least slack that counts as a violated constraint
TIE_TOL = 1e-6  # relative: slacks this close to the largest are a tie


def elastic_problem(problem: ForceProblem, i: int = 0) -> ForceProblem:
    """Return the elastic problem of sample i (a batch of one, unknowns z = [x; s_G; s_q]).

    Parameters
    ----------
    problem : ForceProblem
        The allocation problem.
    i : int
        The sample.
    """
    s = problem.sample(i)
    n, m, p, Q = s.n, s.A.shape[1], s.G.shape[1], s.C.shape[1]
    nz = n + p + Q
    A = np.zeros((1, m, nz))
    A[0, :, :n] = s.A[0]
    G = np.zeros((1, 2 * p + Q, nz))
    G[0, :p, :n] = s.G[0]
    G[0, :p, n:n + p] = -np.eye(p)  # G x - s_G <= h
    G[0, p:, n:] = -np.eye(p + Q)  # s >= 0
    h = np.zeros((1, 2 * p + Q))
    h[0, :p] = s.h[0]
    C = np.zeros((1, Q, 2, nz))
    C[0, :, :, :n] = s.C[0]
    c = np.zeros((1, Q, nz))
    c[0, :, :n] = s.c[0]
    c[0, :, n + p:] = np.eye(Q)  # ||C_q x|| <= c_q . x + s_q
    weight = ELASTIC_WEIGHT * (1.0 + np.abs(s.b).max(initial=0.0) + np.abs(s.h).max(initial=0.0))
    q = np.zeros((1, nz))
    q[0, n:] = weight
    labels = s.row_labels + [(None, "slack >= 0")] * (p + Q)
    return ForceProblem(A, s.b.copy(), G, h, C, c, labels, s.soc_labels, s.dim, s.contacts,
                        s.cone, s.facets, None, None, q)


def socp_backend(name: str | None = None) -> Backend:
    """Return the named backend, or the first backend of the registry that takes cones.

    Raises
    ------
    ProblemError
        The named backend cannot solve second-order cones.
    """
    if name is not None:
        be = get_backend(name)
        if not (be.capabilities.socp and be.capabilities.linear_cost):
            raise ProblemError("backend", f"{name} cannot solve the elastic (conic) problem")
        return be
    for candidate in available_backends():
        be = get_backend(candidate)
        if be.capabilities.socp and be.capabilities.linear_cost:
            return be
    raise SolverError("no installed backend solves second-order cones")  # pragma: no cover


def diagnose(problem: ForceProblem, i: int = 0, backend: str | None = None) -> Diagnosis | None:
    """Which contact and constraint bind, and by how much, for an infeasible sample.

    Parameters
    ----------
    problem : ForceProblem
        The allocation problem.
    i : int
        The sample to diagnose.
    backend : str, optional
        An SOCP-capable backend for the elastic problem (default: the registry's first).

    Returns
    -------
    Diagnosis or None
        None if sample i is feasible (no slack above 1e-7 N) or the elastic problem
        could not be solved.
    """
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
    n, p, Q = problem.n, problem.G.shape[1], problem.C.shape[1]
    elastic = elastic_problem(problem, i)
    try:
        sol = socp_backend(backend).solve(elastic)
    except SolverError:
        return None
    z = sol.x[0]
    if not np.all(np.isfinite(z)):
        return None
    slack = z[n:n + p + Q]
    if slack.size == 0 or slack.max() <= SLACK_TOL:
        return None
    # Symmetric grasps tie: the first row within TIE_TOL of the largest slack binds, so
    # every backend names the same one.
    j = int(np.flatnonzero(slack >= slack.max() - TIE_TOL * (1.0 + slack.max()))[0])
    amount = float(slack[j])
    contact, name = (problem.row_labels + problem.soc_labels)[j]
    return Diagnosis(
        contact=contact, constraint=name, violation=amount,
        message=(
            f"infeasible: at contact {contact} the constraint '{name}' cannot be met; "
            f"the least total violation leaves it short by {amount:.4g} N"
        ),
    )
