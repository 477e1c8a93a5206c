"""``batched:osqp`` and ``batched:clarabel``: all samples as one sparse block problem.

The N per-sample problems share no variables, so the stacked problem is block
diagonal. It is assembled with vectorised index arithmetic (row = i m + r,
column = i n + c for block i), never a Python loop over samples. A block that
is infeasible makes the whole stack infeasible; the stack is then bisected
until the infeasible samples are isolated, so the cost is O(k log N) extra
solves for k infeasible samples.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from planner.backends import clarabel_, osqp_
from planner.backends.base import Backend, Capabilities, accuracy_status, linear_cost
from planner.force_problem import ForceProblem
from planner.force_solution import ForceSolution, status_array
from planner.models import BackendOptions
from planner.status import Status

# One stacked solve: (x or None, status, iterations, build time [s], solve time [s]).
StackResult = tuple[np.ndarray | None, Status, int, float, float]


def block_diag(M: np.ndarray) -> sp.csc_matrix:
    """Block-diagonal sparse matrix of the stack M (N, r, c)."""
    N, r, c = M.shape
    rows = (np.arange(N)[:, None, None] * r + np.arange(r)[None, :, None]) + np.zeros((1, 1, c), int)
    cols = (np.arange(N)[:, None, None] * c + np.arange(c)[None, None, :]) + np.zeros((1, r, 1), int)
    nz = M != 0
    return sp.csc_matrix((M[nz], (rows[nz], cols[nz])), shape=(N * r, N * c))


class _Batched(Backend):
    """Solve the block-diagonal stack, bisecting it around samples that spoil it."""

    def _solve_stack(self, problem: ForceProblem, options: BackendOptions) -> StackResult:
        raise NotImplementedError

    def _solve(self, problem: ForceProblem, options: BackendOptions) -> ForceSolution:
        N, n = problem.size, problem.n
        out = np.full((N, n), np.nan)
        status: list[Status | None] = [None] * N
        iters = np.zeros(N, dtype=int)
        times = {"build": 0.0, "solve": 0.0}

        def run(idx: np.ndarray) -> None:
            sub = problem.subset(idx)
            x, st, it, tb, ts = self._solve_stack(sub, options)
            times["build"] += tb
            times["solve"] += ts
            iters[idx] += it
            if st is not Status.optimal and st is not Status.inaccurate and len(idx) > 1:
                # one infeasible or hard sample spoils the stack: bisect to isolate it
                half = len(idx) // 2
                run(idx[:half])
                run(idx[half:])
                return
            if x is not None and st in (Status.optimal, Status.inaccurate):
                out[idx] = x.reshape(len(idx), n)
                acc = accuracy_status(sub, out[idx], self.tol(options))
                for j, k in enumerate(idx):
                    status[k] = Status(acc[j]) if st is Status.optimal else Status.inaccurate
            else:
                for k in idx:
                    status[k] = st

        run(np.arange(N))
        return ForceSolution(out, status_array(status), iters, times["build"], times["solve"], self.solver,
                             self.version())


class BatchedOSQP(_Batched):
    """All samples in one OSQP problem."""

    name = "batched:osqp"
    solver = "osqp"
    capabilities = Capabilities(qp=True, socp=False, batched=True, warm_start=False)

    def version(self) -> str:
        """Return the OSQP version."""
        import osqp

        return f"osqp {osqp.__version__}"

    def _solve_stack(self, problem: ForceProblem, options: BackendOptions) -> StackResult:
        import osqp

        t0 = time.perf_counter()
        N, n = problem.size, problem.n
        P = sp.identity(N * n, format="csc")
        M = sp.vstack([block_diag(problem.A), block_diag(problem.G)], format="csc")
        lo = np.r_[problem.b.ravel(), np.full(problem.G.shape[1] * N, -np.inf)]
        hi = np.r_[problem.b.ravel(), problem.h.ravel()]
        solver = osqp.OSQP()
        settings = osqp_.SETTINGS.build(self.tol(options), options, "native")
        solver.setup(P, linear_cost(problem).ravel(), M, lo, hi, **settings)
        t1 = time.perf_counter()
        res = solver.solve()
        t2 = time.perf_counter()
        st = osqp_.status_of(res.info)
        x = None if res.x is None or not np.all(np.isfinite(res.x)) else np.asarray(res.x)
        return x, st, int(res.info.iter), t1 - t0, t2 - t1


class BatchedClarabel(_Batched):
    """All samples in one Clarabel problem, exact second-order cones included."""

    name = "batched:clarabel"
    solver = "clarabel"
    capabilities = Capabilities(qp=True, socp=True, batched=True, warm_start=False)

    def version(self) -> str:
        """Return the Clarabel version."""
        import clarabel

        return f"clarabel {clarabel.__version__}"

    def _solve_stack(self, problem: ForceProblem, options: BackendOptions) -> StackResult:
        import clarabel

        t0 = time.perf_counter()
        N, n = problem.size, problem.n
        m, p, Q = problem.A.shape[1], problem.G.shape[1], problem.C.shape[1]
        P = sp.identity(N * n, format="csc")
        blocks = [block_diag(problem.A), block_diag(problem.G)]
        rhs = [problem.b.ravel(), problem.h.ravel()]
        cones: list[Any] = [clarabel.ZeroConeT(N * m)]
        if p:
            cones.append(clarabel.NonnegativeConeT(N * p))
        if Q:
            # s = (c.x, C x) in the second-order cone: rows -[c; C], right-hand side 0.
            S = -np.concatenate([problem.c[:, :, None, :], problem.C], axis=2)  # (N, Q, 3, n)
            blocks.append(block_diag(S.reshape(N, Q * 3, n)))
            rhs.append(np.zeros(N * Q * 3))
            cones += [clarabel.SecondOrderConeT(3)] * (N * Q)
        A = sp.vstack(blocks, format="csc")
        settings = clarabel.DefaultSettings()
        for key, value in clarabel_.SETTINGS.build(self.tol(options), options, "native").items():
            setattr(settings, key, value)
        solver = clarabel.DefaultSolver(P, linear_cost(problem).ravel(), A, np.concatenate(rhs),
                                        cones, settings)
        t1 = time.perf_counter()
        sol = solver.solve()
        t2 = time.perf_counter()
        st = clarabel_.status_of(sol.status)
        x = np.asarray(sol.x) if st in (Status.optimal, Status.inaccurate) else None
        return x, st, int(sol.iterations), t1 - t0, t2 - t1
