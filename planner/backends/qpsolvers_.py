"""``qpsolvers:NAME``: every QP solver that qpsolvers finds installed, one solve per sample.

Statuses: qpsolvers says only whether a solution was found. Where the solver's
native status is in ``Solution.extras`` it is mapped through the table below;
where it is not (daqp, HiGHS, quadprog through qpsolvers), a failed solve is
followed by a phase-one problem on the same solver (minimise the total
violation of the inequality rows, which is always feasible): a positive
minimum certifies infeasibility, otherwise the status is ``failed``.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
import warnings

import numpy as np

from planner.allocation import ForceProblem, ForceSolution
from planner.backends.base import Backend, Capabilities, accuracy_status, status_from_word
from planner.models import BackendOptions, Status

WARM = {"osqp", "proxqp", "piqp", "daqp", "scs", "highs"}



def _settings(solver: str, tol: float, options: BackendOptions) -> dict:
    if solver == "osqp":
        s = dict(eps_abs=tol, eps_rel=tol, polish=True, max_iter=options.max_iterations or 200000)
        if options.time_limit_s:
            s["time_limit"] = options.time_limit_s
        return s
    if solver == "clarabel":
        s = dict(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, max_iter=options.max_iterations or 200)
        if options.time_limit_s:
            s["time_limit"] = options.time_limit_s
        return s
    if solver == "proxqp":
        return dict(eps_abs=tol, eps_rel=0.0, max_iter=options.max_iterations or 10000)
    if solver == "piqp":
        return dict(eps_abs=tol, eps_rel=tol, max_iter=options.max_iterations or 250)
    if solver == "scs":
        s = dict(eps_abs=tol, eps_rel=tol, max_iters=options.max_iterations or 500000)
        if options.time_limit_s:
            s["time_limit_secs"] = options.time_limit_s
        return s
    if solver == "ecos":  # ECOS stalls below 1e-8 ("close to optimal")
        t = max(tol, 1e-8)
        return dict(abstol=t, reltol=t, feastol=t)
    if solver == "highs":
        s = dict(primal_feasibility_tolerance=max(tol, 1e-10), dual_feasibility_tolerance=max(tol, 1e-10),
                 output_flag=False)
        if options.time_limit_s:
            s["time_limit"] = options.time_limit_s
        return s
    return {}


def _native_status(solver: str, extras: dict) -> str | None:
    """The solver's own status word, where qpsolvers keeps it."""
    if solver == "clarabel":
        return str(extras.get("status", "")) or None
    if solver in ("osqp", "proxqp", "piqp") and "info" in extras:
        return str(getattr(extras["info"], "status", "")) or None
    if solver == "ecos":
        return str(extras.get("infostring", "")) or None
    if solver == "scs":
        return str(extras.get("status", "")) or None
    return None


class QpsolversBackend(Backend):
    def __init__(self, solver: str):
        import qpsolvers

        self._qp = qpsolvers
        self.solver_name = solver
        self.name = f"qpsolvers:{solver}"
        self.solver = solver
        self.capabilities = Capabilities(qp=True, socp=False, batched=False,
                                         warm_start=solver in WARM)

    def version(self) -> str:
        import importlib.metadata as md

        pkg = {"proxqp": "proxsuite", "highs": "highspy"}.get(self.solver_name, self.solver_name)
        try:
            v = md.version(pkg)
        except md.PackageNotFoundError:
            v = "unknown"
        return f"qpsolvers {self._qp.__version__}, {pkg} {v}"

    def _one(self, P, q, G, h, A, b, init, settings):
        prob = self._qp.Problem(P, q, G if G.size else None, h if h.size else None, A, b)
        with warnings.catch_warnings(), _quiet_first_highs(self.solver_name):
            warnings.simplefilter("ignore")
            return self._qp.solve_problem(prob, solver=self.solver_name, initvals=init, **settings)

    def _phase_one_violation(self, problem: ForceProblem, i: int, settings) -> float | None:
        """Least total violation of G x <= h subject to A x = b, on this same solver."""
        n, p = problem.n, problem.G.shape[1]
        if p == 0:
            return None
        eps = 1e-6
        P = np.diag(np.r_[np.full(n, eps), np.full(p, eps)])
        q = np.r_[np.zeros(n), np.ones(p)]
        G = np.block([[problem.G[i], -np.eye(p)], [np.zeros((p, n)), -np.eye(p)]])
        h = np.r_[problem.h[i], np.zeros(p)]
        A = np.hstack([problem.A[i], np.zeros((problem.A.shape[1], p))])
        sol = self._one(P, q, G, h, A, problem.b[i], None, settings)
        if not sol.found or sol.x is None:
            return None
        return float(np.sum(sol.x[n:]))

    def _solve(self, problem: ForceProblem, options: BackendOptions) -> ForceSolution:
        tol = self.tol(options)
        settings = _settings(self.solver_name, tol, options)
        N, n = problem.size, problem.n
        P, q = np.eye(n), np.zeros(n)
        out = np.full((N, n), np.nan)
        status: list[Status] = []
        iters = np.zeros(N, dtype=int)
        build = solve = 0.0
        prev = None
        for i in range(N):
            t = time.perf_counter()
            sol = self._one(P, q, problem.G[i], problem.h[i], problem.A[i], problem.b[i],
                            prev if (options.warm_start and self.capabilities.warm_start) else None,
                            settings)
            elapsed = time.perf_counter() - t
            b_t = float(getattr(sol, "build_time", 0.0) or 0.0)
            s_t = float(getattr(sol, "solve_time", 0.0) or 0.0)
            if b_t + s_t == 0.0:
                s_t = elapsed
            build += b_t
            solve += s_t
            extras = sol.extras or {}
            iters[i] = _iterations(self.solver_name, extras)
            if sol.found and sol.x is not None and np.all(np.isfinite(sol.x)):
                out[i] = sol.x
                st = Status(accuracy_status(problem.sample(i), out[i:i + 1], tol)[0])
                prev = sol.x
            else:
                native = _native_status(self.solver_name, extras)
                if native is not None:
                    st = status_from_word(native)
                    if st is Status.inaccurate and sol.x is not None and np.all(np.isfinite(sol.x)):
                        out[i] = sol.x  # an inaccurate answer is kept, and said to be inaccurate
                else:
                    v = self._phase_one_violation(problem, i, settings)
                    st = Status.infeasible if (v is not None and v > 1e-7) else Status.failed
            status.append(st)
        return ForceSolution(out, status, iters, build, solve, self.solver, self.version())


_HIGHS_GREETED = False


@contextlib.contextmanager
def _quiet_first_highs(solver: str):
    """HiGHS writes a copyright banner to the C-level stdout on first use; send it to /dev/null."""
    global _HIGHS_GREETED
    if solver != "highs" or _HIGHS_GREETED:
        yield
        return
    _HIGHS_GREETED = True
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _iterations(solver: str, extras: dict) -> int:
    info = extras.get("info")
    for key in ("iter", "iterations", "num_iter"):
        if info is not None and hasattr(info, key):
            try:
                return int(getattr(info, key))
            except (TypeError, ValueError):
                pass
        if key in extras:
            v = extras[key]
            try:
                return int(np.sum(v))
            except (TypeError, ValueError):
                pass
    return 0
