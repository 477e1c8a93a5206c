"""``batched:osqp`` and ``batched:clarabel``: samples stacked into sparse block problems.

The N per-sample problems share no variables, so a stack of them is block
diagonal. The samples are solved in stacks of ``chunk_size`` (default
:data:`CHUNK_SIZE`) consecutive samples, each one solver problem, so the work and
memory per sample stay flat from 10^3 to 10^6 samples (issue 13, goal 4;
``bench/bench_scaling.py``); ``chunk_size=None`` stacks every sample into one
problem, as before chunking. Each stack's CSC matrix is written directly from the
(N, r, n) blocks with vectorised index arithmetic (row = i r + k, column = i n + j
for block i), never a Python loop over samples. A block that is infeasible makes
its whole stack infeasible; the stack is then bisected until the infeasible
samples are isolated, so the cost is O(k log C) extra solves for k infeasible
samples in stacks of C. Statuses are kept as small integer codes (indices into
:data:`planner.status.Status`) and turned into strings once, at the end.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from planner.backends import clarabel_, osqp_
from planner.backends.base import Backend, Capabilities, accuracy_status, linear_cost
from planner.force_problem import ForceProblem
from planner.force_solution import ForceSolution
from planner.models import BackendOptions
from planner.status import STATUS_DTYPE, Status

# One stacked solve: (x or None, status, iterations, build time [s], solve time [s]).
StackResult = tuple[np.ndarray | None, Status, int, float, float]

CHUNK_SIZE = 512  # samples per stacked solve (bench/bench_scaling.py)

_STATUSES = list(Status)
_CODE = {s: i for i, s in enumerate(_STATUSES)}
_NAMES = np.array([s.value for s in _STATUSES], dtype=STATUS_DTYPE)


def stacked_csc(blocks: list[np.ndarray]) -> sp.csc_matrix:
    """Return the vertical stack of the block-diagonal matrices of ``blocks``, canonical CSC.

    ``blocks[b]`` is (N, r_b, c): block-diagonal matrix b has rows i r_b + k (offset by
    the rows of the matrices above it) and columns i c + j. Zeros are dropped. The
    result equals ``scipy.sparse.vstack([block_diag(B) for B in blocks])`` entry for
    entry, written in column order without a sort.
    """
    N, _, c = blocks[0].shape
    rows_per = [B.shape[1] for B in blocks]
    M = np.concatenate(blocks, axis=1) if len(blocks) > 1 else blocks[0]  # (N, R, c)
    offsets = np.cumsum([0] + [N * r for r in rows_per[:-1]])
    # row index of entry k of block i: offset of its matrix + i r_b + (k - first row of b)
    local = np.concatenate([off + np.arange(r) for off, r in zip(offsets, rows_per, strict=True)])
    start = np.concatenate([np.full(r, r) for r in rows_per])  # r_b for each stacked row k
    Mt = M.transpose(0, 2, 1)  # (N, c, R): column-major within each block
    nz = Mt != 0
    rows = (np.arange(N)[:, None, None] * start[None, None, :] + local[None, None, :])
    rows = np.broadcast_to(rows, Mt.shape)[nz]
    indptr = np.zeros(N * c + 1, dtype=np.int64)
    np.cumsum(nz.sum(axis=2).ravel(), out=indptr[1:])
    shape = (N * sum(rows_per), N * c)
    return sp.csc_matrix((Mt[nz], rows, indptr), shape=shape)


class _Batched(Backend):
    """Solve stacks of ``chunk_size`` samples, bisecting a stack around samples that spoil it.

    Parameters
    ----------
    chunk_size : int or None
        Samples per stacked solve; None stacks all of them into one problem.
    """

    def __init__(self, chunk_size: int | None = CHUNK_SIZE) -> None:
        if chunk_size is not None and chunk_size < 1:
            raise ValueError(f"chunk_size must be positive or None, got {chunk_size}")
        self.chunk_size = chunk_size

    def _solve_stack(self, problem: ForceProblem, options: BackendOptions) -> StackResult:
        raise NotImplementedError

    def _solve(self, problem: ForceProblem, options: BackendOptions) -> ForceSolution:
        N, n = problem.size, problem.n
        out = np.full((N, n), np.nan)
        codes = np.full(N, _CODE[Status.failed], dtype=np.int8)  # unset: failed
        iters = np.zeros(N, dtype=int)
        times = [0.0, 0.0]
        tol = self.tol(options)
        optimal = Status.optimal.value

        def run(lo: int, hi: int) -> None:
            sub = problem.subset(slice(lo, hi))
            x, st, it, tb, ts = self._solve_stack(sub, options)
            times[0] += tb
            times[1] += ts
            iters[lo:hi] += it
            if st is not Status.optimal and st is not Status.inaccurate and hi - lo > 1:
                # one infeasible or hard sample spoils the stack: bisect to isolate it
                mid = lo + (hi - lo) // 2
                run(lo, mid)
                run(mid, hi)
                return
            if x is not None and st in (Status.optimal, Status.inaccurate):
                out[lo:hi] = x.reshape(hi - lo, n)
                if st is Status.optimal:
                    acc = accuracy_status(sub, out[lo:hi], tol)
                    codes[lo:hi] = np.where(acc == optimal, _CODE[Status.optimal],
                                            _CODE[Status.inaccurate])
                else:
                    codes[lo:hi] = _CODE[Status.inaccurate]
            else:
                codes[lo:hi] = _CODE[st]

        step = N if self.chunk_size is None else self.chunk_size
        for lo in range(0, N, max(step, 1)):
            run(lo, min(lo + step, N))
        return ForceSolution(out, _NAMES[codes], iters, times[0], times[1], self.solver,
                             self.version())


class BatchedOSQP(_Batched):
    """Stacks of samples as OSQP problems."""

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
        M = stacked_csc([problem.A, problem.G])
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
    """Stacks of samples as Clarabel problems, exact second-order cones included."""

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
        blocks = [problem.A, problem.G]
        rhs = [problem.b.ravel(), problem.h.ravel()]
        cones: list[Any] = [clarabel.ZeroConeT(N * m)]
        if p:
            cones.append(clarabel.NonnegativeConeT(N * p))
        if Q:
            # s = (c.x, C x) in the second-order cone: rows -[c; C], right-hand side 0.
            S = -np.concatenate([problem.c[:, :, None, :], problem.C], axis=2)  # (N, Q, 3, n)
            blocks.append(S.reshape(N, Q * 3, n))
            rhs.append(np.zeros(N * Q * 3))
            cones += [clarabel.SecondOrderConeT(3)] * (N * Q)
        A = stacked_csc(blocks)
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
