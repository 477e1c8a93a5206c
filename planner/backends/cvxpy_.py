"""``cvxpy:SOLVER``: a parameterised cvxpy problem, built once, re-solved per sample.

The problem data enter as cvxpy Parameters (DPP), so cvxpy canonicalises once
and each re-solve only refills the numbers.
"""

from __future__ import annotations

import time

import numpy as np

from planner.allocation import ForceProblem, ForceSolution
from planner.backends.base import Backend, Capabilities, accuracy_status
from planner.models import BackendOptions, Status

SOLVERS = {
    # name: (socp, warm_start)
    "CLARABEL": (True, False),
    "OSQP": (False, True),
    "SCS": (True, True),
    "ECOS": (True, False),
}


def _settings(solver: str, tol: float, options: BackendOptions) -> dict:
    s: dict = {}
    if solver == "CLARABEL":
        s.update(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, tol_ktratio=1e-8,
                 max_iter=options.max_iterations or 200)
        if options.time_limit_s:
            s["time_limit"] = options.time_limit_s
    elif solver == "OSQP":
        s.update(eps_abs=tol, eps_rel=tol, polish=True, max_iter=options.max_iterations or 200000,
                 eps_prim_inf=1e-7, eps_dual_inf=1e-7)
        if options.time_limit_s:
            s["time_limit"] = options.time_limit_s
    elif solver == "SCS":
        s.update(eps_abs=tol, eps_rel=tol, max_iters=options.max_iterations or 500000,
                 eps_infeas=1e-9)
        if options.time_limit_s:
            s["time_limit_secs"] = options.time_limit_s
    elif solver == "ECOS":
        t = max(tol, 1e-8)  # ECOS stalls below 1e-8
        s.update(abstol=t, reltol=t, feastol=t, max_iters=options.max_iterations or 200)
    return s


class CvxpyBackend(Backend):
    def __init__(self, solver: str):
        import cvxpy as cp

        self._cp = cp
        self.solver_name = solver
        self.name = f"cvxpy:{solver}"
        self.solver = f"cvxpy+{solver.lower()}"
        socp, warm = SOLVERS[solver]
        self.capabilities = Capabilities(qp=True, socp=socp, batched=False, warm_start=warm)
        cp_ = cp
        self._status = {
            cp_.OPTIMAL: Status.optimal,
            cp_.OPTIMAL_INACCURATE: Status.inaccurate,
            cp_.INFEASIBLE: Status.infeasible,
            cp_.INFEASIBLE_INACCURATE: Status.infeasible_inaccurate,
            cp_.UNBOUNDED: Status.failed,
            cp_.UNBOUNDED_INACCURATE: Status.failed,
            cp_.USER_LIMIT: Status.max_iterations,
            cp_.SOLVER_ERROR: Status.numerical_error,
        }

    def version(self) -> str:
        import importlib.metadata as md

        pkg = {"CLARABEL": "clarabel", "OSQP": "osqp", "SCS": "scs", "ECOS": "ecos"}[self.solver_name]
        return f"cvxpy {self._cp.__version__}, {pkg} {md.version(pkg)}"

    def _build(self, problem: ForceProblem):
        cp = self._cp
        m, n = problem.A.shape[1:]
        p = problem.G.shape[1]
        Q = problem.C.shape[1]
        x = cp.Variable(n)
        A, b = cp.Parameter((m, n)), cp.Parameter(m)
        cons = [A @ x == b]
        G = h = None
        if p:
            G, h = cp.Parameter((p, n)), cp.Parameter(p)
            cons.append(G @ x <= h)
        Cs, cs = [], []
        for _ in range(Q):
            C, c = cp.Parameter((2, n)), cp.Parameter(n)
            cons.append(cp.norm(C @ x) <= c @ x)
            Cs.append(C)
            cs.append(c)
        prob = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(x)), cons)
        return prob, x, A, b, G, h, Cs, cs

    def _solve(self, problem: ForceProblem, options: BackendOptions) -> ForceSolution:
        cp = self._cp
        t0 = time.perf_counter()
        prob, x, A, b, G, h, Cs, cs = self._build(problem)
        build = time.perf_counter() - t0
        settings = _settings(self.solver_name, self.tol(options), options)
        N, n = problem.size, problem.n
        out = np.full((N, n), np.nan)
        status: list[Status] = []
        iters = np.zeros(N, dtype=int)
        solve = 0.0
        for i in range(N):
            A.value, b.value = problem.A[i], problem.b[i]
            if G is not None:
                G.value, h.value = problem.G[i], problem.h[i]
            for q in range(len(Cs)):
                Cs[q].value, cs[q].value = problem.C[i, q], problem.c[i, q]
            t = time.perf_counter()
            try:
                prob.solve(solver=self.solver_name, warm_start=options.warm_start and
                           self.capabilities.warm_start, **settings)
                st = self._status.get(prob.status, Status.failed)
            except cp.SolverError:
                st = Status.numerical_error
            dt = time.perf_counter() - t
            if i == 0:  # the first solve canonicalises the parameterised problem: build time
                build += dt
            else:
                solve += dt
            stats = prob.solver_stats
            iters[i] = int(stats.num_iters or 0) if stats is not None else 0
            if st in (Status.optimal, Status.inaccurate) and x.value is not None:
                out[i] = x.value
                if st is Status.optimal:
                    st = Status(accuracy_status(problem.sample(i), out[i:i + 1], self.tol(options))[0])
            status.append(st)
        return ForceSolution(out, status, iters, build, solve, self.solver, self.version())
