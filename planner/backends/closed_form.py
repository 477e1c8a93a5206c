"""``closed-form``: the analytic solution for problems with a one-dimensional null space.

Planar two-contact allocation (Section 3.1): the balance equations A f = w
(Eqs. (29)-(30)) have rank 3 in 4 unknowns, and their null space is the squeeze
N = (e12, -e12) / sqrt(2) of Eq. (18). Every balanced force is
f = f_m + lambda N with f_m = A^+ w the minimum-norm manipulation forces, and
|f|^2 = |f_m|^2 + lambda^2, so the QP reduces to: minimise |lambda| over the
interval that the linear cone and critical-force rows (G f <= h) leave:

    (G N) lambda <= h - G f_m      ->      lambda* = clip(0, lo, hi).

With f_cc^d active this is Eq. (37): f_1.e12 = f_cc^d + |c| + c with
c = f_m1.e12. The whole trajectory is one vectorised numpy pass; lo > hi is
infeasible.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from planner.backends.base import Backend, Capabilities, Timer, accuracy_status
from planner.errors import ProblemError
from planner.force_problem import ForceProblem, residuals
from planner.force_solution import ForceSolution
from planner.kernels import det3, gram, solve3
from planner.models import BackendOptions
from planner.status import STATUS_DTYPE, Status

CHUNK_SIZE = 4096  # samples per vectorised pass (bench/bench_scaling.py)


class ClosedForm(Backend):
    """The analytic minimum-norm allocation of Section 3.1, vectorised over samples.

    Parameters
    ----------
    chunk_size : int or None
        Samples per vectorised pass; None takes all of them in one pass.
    """

    name = "closed-form"
    solver = "numpy"
    # No linear cost, so no ``weighted`` objective (it is a linear cost after scaling).
    capabilities = Capabilities(qp=True, socp=False, batched=True, warm_start=False,
                                linear_cost=False,
                                objectives=frozenset({"min_norm", "max_margin"}))

    def __init__(self, chunk_size: int | None = CHUNK_SIZE) -> None:
        if chunk_size is not None and chunk_size < 1:
            raise ValueError(f"chunk_size must be positive or None, got {chunk_size}")
        self.chunk_size = chunk_size

    def version(self) -> str:
        """Return the numpy version."""
        return f"numpy {np.__version__}"

    def supports(self, dim: int, contacts: int, objective: str = "min_norm") -> str | None:
        """Planar two-contact problems only (a one-dimensional null space), and no ``weighted``."""
        if dim != 2 or contacts != 2:
            return (f"{self.name} solves planar two-contact allocations only (a one-dimensional "
                    f"null space); this one has {contacts} contacts in {dim}D")
        return super().supports(dim, contacts, objective)

    def _solve(self, problem: ForceProblem, options: BackendOptions) -> ForceSolution:
        with Timer() as t_build:
            m, n = problem.A.shape[1:]
            if n - m != 1:
                raise ProblemError(
                    "contacts",
                    "closed-form solves problems with a one-dimensional null space "
                    f"(planar two-contact allocation); this one has {n - m}",
                )
            N = problem.size
            x = np.empty((N, n))
            status = np.empty(N, dtype=STATUS_DTYPE)
            lo, hi, bal, viol = (np.empty(N) for _ in range(4))
            feasible = np.empty(N, dtype=bool)
        tol = self.tol(options)
        step = N if self.chunk_size is None else self.chunk_size
        with Timer() as t_solve:
            # Chunks of consecutive samples keep every temporary in cache: the time per
            # sample stays flat from 10^3 to 10^6 samples (bench/bench_scaling.py).
            for start in range(0, N, max(step, 1)):
                sl = slice(start, min(start + step, N))
                _solve_chunk(problem.subset(sl), tol, x[sl], status[sl], lo[sl], hi[sl],
                             bal[sl], viol[sl], feasible[sl])
        extras: dict[str, object] = {"lambda_interval": (lo, hi)}
        if feasible.all():
            extras["residuals"] = (bal, viol)  # reused by the plan: the same x
        return ForceSolution(
            x, status, np.zeros(N, dtype=int), t_build.total, t_solve.total,
            self.solver, self.version(), extras,
        )


def _solve_chunk(problem: ForceProblem, tol: float, x: np.ndarray, status: np.ndarray,
                 lo: np.ndarray, hi: np.ndarray, bal: np.ndarray, viol: np.ndarray,
                 feasible: np.ndarray) -> None:
    """Solve the samples of ``problem`` into the given output rows (Section 3.1, Eq. (37)).

    Writes x (C, n) [N], status (C,), the squeeze interval lo, hi (C,) [N], the balance
    residual and cone violation (C,) of Eqs. (29)-(30), (16), (33)-(34) (of x with NaN
    rows zeroed) and the feasible mask (C,).
    """
    m, n = problem.A.shape[1:]
    A = problem.A
    # Null vector by cofactors: N_j = (-1)^j det(A without column j).
    det: Callable[[np.ndarray], np.ndarray] = det3 if m == 3 else np.linalg.det
    cols = [[k for k in range(n) if k != j] for j in range(n)]
    minors = np.stack([det(A[:, :, c]) for c in cols], axis=1)
    null = minors * (-1.0) ** np.arange(n)
    norm = np.linalg.norm(null, axis=1, keepdims=True)
    null /= norm
    # Minimum-norm particular solution f_m = A^T (A A^T)^-1 b (Section 3.1, [19]).
    AAt = gram(A)

    def solve(rhs: np.ndarray) -> np.ndarray:
        return solve3(AAt, rhs) if m == 3 else np.linalg.solve(AAt, rhs[..., None])[..., 0]

    f_m = np.einsum("nik,ni->nk", A, solve(problem.b))
    # Normal equations square the conditioning, which is poor when f_cc^d << |f_r|
    # (the contacts close in, Figure 5(b)); a step of iterative refinement and a
    # projection off the null space restore the residual to round-off.
    for _ in range(1):
        resid = problem.b - np.einsum("nik,nk->ni", A, f_m)
        f_m = f_m + np.einsum("nik,ni->nk", A, solve(resid))
        f_m = f_m - np.einsum("nk,nk->n", f_m, null)[:, None] * null
    a = np.einsum("npk,nk->np", problem.G, null)
    c = problem.h - np.einsum("npk,nk->np", problem.G, f_m)
    eps = 1e-14
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = c / a
    lo[:] = np.where(a < -eps, ratio, -np.inf).max(axis=1, initial=-np.inf)
    hi[:] = np.where(a > eps, ratio, np.inf).min(axis=1, initial=np.inf)
    flat_bad = np.any((np.abs(a) <= eps) & (c < -1e-9), axis=1)
    feasible[:] = (lo <= hi + 1e-12) & ~flat_bad
    lam = np.clip(0.0, lo, hi)
    x[:] = f_m + lam[:, None] * null
    x[~feasible] = np.nan
    if problem.infeasible_equalities is not None:
        bad = problem.infeasible_equalities > 0
        x[bad] = np.nan
        feasible &= ~bad
    # inaccurate is never optimal: check what the arithmetic gave
    res = residuals(problem, np.where(feasible[:, None], x, 0.0))
    bal[:], viol[:] = res
    status[:] = np.where(feasible, accuracy_status(problem, x, tol, res), Status.infeasible.value)
