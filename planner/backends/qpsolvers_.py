"""``qpsolvers:NAME``: every QP solver that qpsolvers finds installed, one solve per sample.

Statuses: qpsolvers says only whether a solution was found. Where the solver's
native status is in ``Solution.extras`` it is mapped through that solver's own
table (:data:`STATUS_MAP`: Clarabel's, OSQP's, SCS's and ECOS's from their
modules, proxqp's, PIQP's and HiGHS's here; ProxQP and HiGHS are driven through
their own Python APIs, :func:`_proxqp_solve` and :func:`_highs_solve`);
where it is not (daqp, quadprog through qpsolvers), a failed solve is
followed by a phase-one problem on the same solver (minimise the total
violation of the inequality rows, which is always feasible): a positive
minimum certifies infeasibility, otherwise the status is ``failed``.

Thin paths (:data:`THIN`, the default; ``QpsolversBackend(solver, thin=False)`` is the
generic path, every sample through ``qpsolvers.solve_problem``, kept as their reference):
each solver is called through its own API with the data qpsolvers' adapter would give
it, the same settings table, warm start and statuses, skipping qpsolvers' per-call
``Problem`` checks and conversions (bench/bench_backends.py measures both against the
solver driven directly). ``qpsolvers:daqp`` calls ``daqp.solve`` per sample on rows
``[G; A]`` stacked once for the whole batch (``sense`` 5 marks the equalities).
``qpsolvers:osqp`` sets one OSQP workspace up for the batch and updates q, l, u and the
values of A per sample (one sparsity pattern, the union of the samples'). ProxQP
(``proxqp.dense.QP``) and PIQP (``piqp.DenseSolver``) are set up once and updated per
sample, preconditioner recomputed as a new set-up would; HiGHS keeps one ``Highs`` with
its options and is passed each sample's model. quadprog, Clarabel, SCS and ECOS take a
new problem per sample (quadprog and ECOS keep no workspace, SCS's can update only b and
c, Clarabel's update of A was no faster than a new solver), built from arrays stacked once (:data:`_STEPS`). A failed sample of a solver without a native status
(daqp, quadprog) still gets its phase-one diagnosis through qpsolvers. All give what the
generic path gives, to 1e-9 N, with the same statuses (tests/planner/test_thin_backends.py).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Mapping
from ctypes import c_int
from typing import Any

import numpy as np

from planner.backends import clarabel_, ecos_, osqp_, scs_
from planner.backends.base import (
    Backend,
    Capabilities,
    SolverSettings,
    accuracy_status,
    linear_cost,
    lookup_status,
)
from planner.force_problem import ForceProblem
from planner.force_solution import ForceSolution, status_array
from planner.models import BackendOptions
from planner.status import Status

# Solvers called through their own API per sample (see the module docstring).
THIN = {"daqp", "osqp", "quadprog", "proxqp", "piqp", "clarabel", "scs", "ecos", "highs"}

WARM = {"osqp", "proxqp", "piqp", "daqp", "scs", "highs"}

# qpsolvers hands ECOS a QP as an SOCP with the epigraph t >= |x|^2 / 2 of the objective,
# so t reaches 1e6 for kilonewton loads; ECOS then stopped with numerical_error or
# infeasible_inaccurate on 17 of 100 feasible problems of bench/bench_agreement.py with
# loads of 0.8-2 kN. It solves in units of the load instead: x = s y with
# s = max(1, |b|, |h|) (ecos_.load_scale; its tolerances divided by s, ecos_.scaled_settings).
LOAD_SCALED = {"ecos"}

# proxsuite's documented ``proxqp.QPSolverOutput`` members, by name.
PROXQP_STATUS_MAP: dict[str, Status] = {
    "PROXQP_SOLVED": Status.optimal,
    "PROXQP_MAX_ITER_REACHED": Status.max_iterations,
    "PROXQP_PRIMAL_INFEASIBLE": Status.infeasible,
    # Only with primal_infeasibility_solving (off here): the closest feasible problem was solved.
    "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE": Status.infeasible,
    "PROXQP_DUAL_INFEASIBLE": Status.failed,  # 1/2 |x|^2 is bounded below
    "PROXQP_NOT_RUN": Status.failed,
}

# PIQP's documented ``piqp.Status`` members, by name.
PIQP_STATUS_MAP: dict[str, Status] = {
    "PIQP_SOLVED": Status.optimal,
    "PIQP_MAX_ITER_REACHED": Status.max_iterations,
    "PIQP_PRIMAL_INFEASIBLE": Status.infeasible,
    "PIQP_DUAL_INFEASIBLE": Status.failed,  # 1/2 |x|^2 is bounded below
    "PIQP_NUMERICS": Status.numerical_error,
    "PIQP_UNSOLVED": Status.failed,
    "PIQP_INVALID_SETTINGS": Status.failed,
}

# HiGHS's documented ``highspy.HighsModelStatus`` members, by name.
HIGHS_STATUS_MAP: dict[str, Status] = {
    "kOptimal": Status.optimal,
    "kInfeasible": Status.infeasible,
    # 1/2 |x|^2 is bounded below, so "infeasible or unbounded" can only be infeasible.
    "kUnboundedOrInfeasible": Status.infeasible_inaccurate,
    "kUnbounded": Status.failed,
    "kTimeLimit": Status.time_limit,
    "kIterationLimit": Status.max_iterations,
    "kSolveError": Status.numerical_error,
    "kNotset": Status.failed,
    "kLoadError": Status.failed,
    "kModelError": Status.failed,
    "kPresolveError": Status.failed,
    "kPostsolveError": Status.failed,
    "kModelEmpty": Status.failed,
    "kObjectiveBound": Status.failed,
    "kObjectiveTarget": Status.failed,
    "kUnknown": Status.failed,
    "kSolutionLimit": Status.failed,
    "kInterrupt": Status.failed,
    "kMemoryLimit": Status.failed,
    "kHighsInterrupt": Status.failed,
}

# Each solver's native status table, as qpsolvers hands the status over (HiGHS's as
# _highs_solve hands it over); daqp and quadprog hand over none (see the module docstring).
STATUS_MAP: dict[str, Mapping[Any, Status]] = {
    "clarabel": clarabel_.STATUS_MAP,
    "osqp": osqp_.STATUS_MAP,
    "scs": scs_.STATUS_MAP,
    "ecos": ecos_.STATUS_MAP,
    "proxqp": PROXQP_STATUS_MAP,
    "piqp": PIQP_STATUS_MAP,
    "highs": HIGHS_STATUS_MAP,
}


def _enum_name(value: Any) -> str:
    return str(getattr(value, "name", value)).rsplit(".", 1)[-1]


# How to read the native status out of ``Solution.extras``, solver by solver.
_NATIVE: dict[str, Callable[[dict[str, Any]], Any]] = {
    "clarabel": lambda e: str(e["status"]),
    "osqp": lambda e: _osqp_name(e["info"]),
    "scs": lambda e: scs_.status_name(e["status_val"]),
    "ecos": lambda e: int(e["exitFlag"]),
    "proxqp": lambda e: _enum_name(e["info"].status),
    "piqp": lambda e: _enum_name(e["info"].status),
    "highs": lambda e: _enum_name(e["model_status"]),
}


def _osqp_name(info: Any) -> str:
    import osqp

    return osqp.SolverStatus(int(info.status_val)).name


SETTINGS: dict[str, SolverSettings] = {
    "clarabel": clarabel_.SETTINGS,
    "osqp": osqp_.SETTINGS,
    "scs": scs_.SETTINGS,
    "ecos": ecos_.SETTINGS,
    # ProxQP's primal-infeasibility test has eps_primal_inf = 1e-4 by default
    # (proxqp::Settings in its documentation): on feasible allocations with loads of a few
    # hundred newtons it fired after 7-15 iterations (bench/bench_agreement.py found 5 in
    # 1200). qpsolvers' functional call cannot set it, so ProxQP is driven through
    # proxsuite's own ``proxqp.dense.QP`` settings (see QpsolversBackend._one); 1e-6 removes
    # every false verdict of the sweep at no measurable cost (1e-8 is 7x slower).
    # max_iter 1000, not proxsuite's 10000: on 1000 allocations of bench_agreement's sweep
    # (seeds 1, 2) ProxQP took at most 120 iterations, while a degenerate 15-contact one
    # (loads of 9e6 N, coordinates from 1e-300 to 1e3 m) ran to the limit, 5.8 s at 10000
    # and 0.3 s at 1000, both ending in max_iterations.
    "proxqp": SolverSettings(tolerance=("eps_abs",),
                             fixed={"eps_rel": 0.0, "eps_primal_inf": 1e-6},
                             max_iterations=("max_iter", 1000)),
    "piqp": SolverSettings(tolerance=("eps_abs", "eps_rel"), max_iterations=("max_iter", 250)),
    # HiGHS options (its documentation's option list): a time limit [s] and a QP iteration
    # limit are always passed, so no solve can hang (its QP solver cycled for 958000
    # iterations in 3 s on a 25-variable phase-one problem); our time_limit_s replaces it.
    "highs": SolverSettings(
        tolerance=("primal_feasibility_tolerance", "dual_feasibility_tolerance"),
        tolerance_floor=1e-10, time_limit="time_limit",
        max_iterations=("qp_iteration_limit", 10000),
        fixed={"output_flag": False, "time_limit": 10.0},
    ),
}


def native_status(solver: str, extras: dict[str, Any]) -> Status | None:
    """Our status from the native status qpsolvers keeps in ``extras``, or None if it keeps none."""
    read = _NATIVE.get(solver)
    if read is None or not extras:
        return None
    return lookup_status(STATUS_MAP[solver], read(extras), solver)


class QpsolversBackend(Backend):
    """One solver through qpsolvers, one solve per sample."""

    def __init__(self, solver: str, thin: bool = True) -> None:
        """``thin=False`` sends every solver through qpsolvers (the reference for THIN)."""
        import qpsolvers

        self.thin = thin
        self._version: str | None = None
        self._qp = qpsolvers
        self.solver_name = solver
        self.name = f"qpsolvers:{solver}"
        self.solver = solver
        self.capabilities = Capabilities(qp=True, socp=False, batched=False,
                                         warm_start=solver in WARM)

    def version(self) -> str:
        """Versions of qpsolvers and the solver package (read once: 2 ms per metadata read)."""
        import importlib.metadata as md

        if self._version is None:
            pkg = {"proxqp": "proxsuite", "highs": "highspy"}.get(self.solver_name,
                                                                  self.solver_name)
            try:
                v = md.version(pkg)
            except md.PackageNotFoundError:
                v = "unknown"
            self._version = f"qpsolvers {self._qp.__version__}, {pkg} {v}"
        return self._version

    def _one(self, P: np.ndarray, q: np.ndarray, G: np.ndarray, h: np.ndarray, A: np.ndarray,
             b: np.ndarray, init: np.ndarray | None, settings: dict[str, Any]) -> Any:
        prob = self._qp.Problem(P, q, G if G.size else None, h if h.size else None, A, b)
        if self.solver_name == "proxqp":
            return _proxqp_solve(prob, init, settings)
        with warnings.catch_warnings(), _quiet_first_highs(self.solver_name):
            warnings.simplefilter("ignore")
            if self.solver_name == "highs":
                return _highs_solve(prob, settings)
            return self._qp.solve_problem(prob, solver=self.solver_name, initvals=init, **settings)

    def _phase_one_violation(self, problem: ForceProblem, i: int, settings: dict[str, Any]
                             ) -> float | None:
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
        table = SETTINGS.get(self.solver_name)
        settings = {} if table is None else table.build(tol, options, "qpsolvers")
        if self.thin and self.solver_name == "daqp":
            return self._solve_daqp(problem, options, tol, settings)
        if self.thin and self.solver_name == "osqp" and problem.size:
            return self._solve_osqp(problem, options, tol, settings)
        if self.thin and self.solver_name in _STEPS and problem.size:
            return self._solve_stepped(problem, options, tol, settings)
        return self._solve_generic(problem, options, tol, settings)

    def _solve_daqp(self, problem: ForceProblem, options: BackendOptions, tol: float,
                    settings: dict[str, Any]) -> ForceSolution:
        """Every sample by ``daqp.solve`` directly: 1/2 |x|^2 + q.x, [G; A] x <= [h; b].

        The rows of A are equalities (DAQP's ``sense`` 5, as qpsolvers' adapter sets
        them); ``blower`` is DAQP's -1e30 for "none". A sample is found when the exit
        flag is positive (qpsolvers' rule); its status is then the accuracy check of
        :func:`~planner.backends.base.accuracy_status`, otherwise the phase-one verdict.
        """
        import daqp

        t0 = time.perf_counter()
        N, n, p, m = problem.size, problem.n, problem.G.shape[1], problem.A.shape[1]
        H, q = np.eye(n), np.ascontiguousarray(linear_cost(problem), dtype=float)
        rows = np.ascontiguousarray(np.concatenate([problem.G, problem.A], axis=1), dtype=float)
        upper = np.ascontiguousarray(np.concatenate([problem.h, problem.b], axis=1), dtype=float)
        lower = np.full(p + m, -1e30)
        sense = np.zeros(p + m, dtype=c_int)
        sense[p:] = 5
        warm = options.warm_start and self.capabilities.warm_start
        out = np.full((N, n), np.nan)
        found = np.zeros(N, dtype=bool)
        iters = np.zeros(N, dtype=int)
        build = time.perf_counter() - t0
        solve = 0.0
        prev = None
        for i in range(N):
            t = time.perf_counter()
            x, _, flag, info = daqp.solve(H, q[i], rows[i], upper[i], lower, sense,
                                          primal_start=prev if warm else None, **settings)
            solve += time.perf_counter() - t
            iters[i] = info["iterations"]
            if flag > 0 and np.isfinite(x).all():
                out[i] = x
                found[i] = True
                prev = x
        status = np.empty(N, dtype=object)
        status[found] = accuracy_status(problem, out, tol)[found]
        for j in np.flatnonzero(~found).tolist():  # no native status from daqp: phase one
            v = self._phase_one_violation(problem, j, settings)
            status[j] = (Status.infeasible if (v is not None and v > 1e-7)
                         else Status.failed).value
        return ForceSolution(out, status_array(status), iters, build, solve, self.solver,
                             self.version())

    def _solve_osqp(self, problem: ForceProblem, options: BackendOptions, tol: float,
                    settings: dict[str, Any]) -> ForceSolution:
        """One OSQP workspace for the batch: set up once, ``update`` q, l, u and A per sample.

        The constraint matrix ``[G; A]`` (l = [-inf; b], u = [h; b], as qpsolvers' OSQP
        adapter stacks it) is set up on the union of the samples' sparsity patterns, so
        every sample is a value update (``Ax``) of one factorised structure. OSQP warm
        starts each sample from the previous one's primal and dual iterates when
        ``warm_start`` is on (after a sample without a solution, from the last solution
        found and zero duals); with it off every sample starts from zero, as a fresh
        workspace does. Statuses as the generic path: ``OSQP_SOLVED`` is checked for
        accuracy, any other is mapped through :data:`planner.backends.osqp_.STATUS_MAP`.
        """
        import osqp
        import scipy.sparse as sp

        t0 = time.perf_counter()
        N, n, p, m = problem.size, problem.n, problem.G.shape[1], problem.A.shape[1]
        q = np.ascontiguousarray(linear_cost(problem), dtype=float)
        M = np.concatenate([problem.G, problem.A], axis=1)
        cols, rows = np.nonzero(np.any(M != 0.0, axis=0).T)  # CSC order: by column, then row
        # C-contiguous: OSQP reads the arrays it is given as raw memory
        values = np.ascontiguousarray(M[:, rows, cols], dtype=float)
        indptr = np.r_[0, np.cumsum(np.bincount(cols, minlength=n))].astype(np.int32)
        lower = np.ascontiguousarray(np.concatenate([np.full((N, p), -np.inf), problem.b], axis=1))
        upper = np.ascontiguousarray(np.concatenate([problem.h, problem.b], axis=1), dtype=float)
        warm = bool(options.warm_start and self.capabilities.warm_start)
        work = osqp.OSQP()
        work.setup(P=sp.eye(n, format="csc"), q=q[0].copy(),
                   A=sp.csc_matrix((values[0].copy(), rows.astype(np.int32), indptr),
                                   shape=(p + m, n)),
                   l=lower[0].copy(), u=upper[0].copy(), verbose=False, warm_starting=warm,
                   **settings)
        out = np.full((N, n), np.nan)
        found = np.zeros(N, dtype=bool)
        iters = np.zeros(N, dtype=int)
        status = np.empty(N, dtype=object)
        build = time.perf_counter() - t0
        solve = 0.0
        prev, restart = None, False
        solved = osqp.SolverStatus.OSQP_SOLVED
        for i in range(N):
            t = time.perf_counter()
            work.update(q=q[i], l=lower[i], u=upper[i], Ax=values[i])  # build: the update
            if restart:  # the last iterates led nowhere: from the last solution found
                work.warm_start(x=np.zeros(n) if prev is None else prev, y=np.zeros(p + m))
                restart = False
            t1 = time.perf_counter()
            res = work.solve(raise_error=False)
            solve += time.perf_counter() - t1
            build += t1 - t
            iters[i] = res.info.iter
            x = res.x
            finite = x is not None and bool(np.all(np.isfinite(x)))
            if res.info.status_val == solved and finite:
                out[i] = x
                found[i] = True
                prev = out[i]
                continue
            restart = warm
            status[i] = osqp_.status_of(res.info).value
            if status[i] == Status.inaccurate.value and finite:
                out[i] = x  # an inaccurate answer is kept, and said to be inaccurate
        status[found] = accuracy_status(problem, out, tol)[found]
        return ForceSolution(out, status_array(status), iters, build, solve, self.solver,
                             self.version())

    def _solve_stepped(self, problem: ForceProblem, options: BackendOptions, tol: float,
                       settings: dict[str, Any]) -> ForceSolution:
        """Every sample through the solver's own API (:data:`_STEPS`), the generic path's rules.

        A sample the solver calls solved (with a finite x) is checked for accuracy, once
        for the batch; any other gets the solver's native status through
        :data:`STATUS_MAP` (an inaccurate x is kept), or, for a solver without one
        (quadprog), the phase-one verdict through qpsolvers, as in ``_solve_generic``.
        """
        t0 = time.perf_counter()
        N, n = problem.size, problem.n
        warm = bool(options.warm_start and self.capabilities.warm_start)
        step = _STEPS[self.solver_name](problem, settings)
        out = np.full((N, n), np.nan)
        found = np.zeros(N, dtype=bool)
        iters = np.zeros(N, dtype=int)
        status = np.empty(N, dtype=object)
        build = time.perf_counter() - t0
        solve = 0.0
        prev = None
        table = STATUS_MAP.get(self.solver_name)
        for i in range(N):
            t = time.perf_counter()
            x, ok, native, iters[i], b_t = step(i, prev if warm else None)
            dt = time.perf_counter() - t
            build += b_t
            solve += dt - b_t
            finite = x is not None and bool(np.all(np.isfinite(x)))
            if ok and finite:
                out[i] = x
                found[i] = True
                prev = out[i]
            elif table is not None and native is not None:
                st = lookup_status(table, native, self.solver_name)
                status[i] = st.value
                if st is Status.inaccurate and finite:
                    out[i] = x  # an inaccurate answer is kept, and said to be inaccurate
            else:
                v = self._phase_one_violation(problem, i, settings)
                status[i] = (Status.infeasible if (v is not None and v > 1e-7)
                             else Status.failed).value
        if found.any():
            status[found] = accuracy_status(problem, out, tol)[found]
        return ForceSolution(out, status_array(status), iters, build, solve, self.solver,
                             self.version())

    def _solve_generic(self, problem: ForceProblem, options: BackendOptions, tol: float,
                       settings: dict[str, Any]) -> ForceSolution:
        """Every sample through ``qpsolvers.solve_problem``."""
        N, n = problem.size, problem.n
        P, q = np.eye(n), linear_cost(problem)
        out = np.full((N, n), np.nan)
        status: list[Status] = []
        iters = np.zeros(N, dtype=int)
        build = solve = 0.0
        prev = None
        for i in range(N):
            t = time.perf_counter()
            # Solved in units of the load for the solvers in LOAD_SCALED: x = s y.
            s_i = (ecos_.load_scale(problem.b[i], problem.h[i])
                   if self.solver_name in LOAD_SCALED else 1.0)
            sol = self._one(P, q[i] / s_i, problem.G[i], problem.h[i] / s_i, problem.A[i],
                            problem.b[i] / s_i,
                            prev / s_i if (prev is not None and options.warm_start
                                           and self.capabilities.warm_start) else None,
                            ecos_.scaled_settings(settings, s_i) if s_i != 1.0 else settings)
            if s_i != 1.0 and sol.x is not None:
                sol.x = np.asarray(sol.x) * s_i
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
                native = native_status(self.solver_name, extras)
                if native is not None:
                    st = native
                    if st is Status.inaccurate and sol.x is not None and np.all(np.isfinite(sol.x)):
                        out[i] = sol.x  # an inaccurate answer is kept, and said to be inaccurate
                else:
                    v = self._phase_one_violation(problem, i, settings)
                    st = Status.infeasible if (v is not None and v > 1e-7) else Status.failed
            status.append(st)
        return ForceSolution(out, status_array(status), iters, build, solve, self.solver, self.version())


# A thin path's per-sample step: (i, warm start or None) -> (x or None, solved, native
# status or None, iterations, seconds of it spent building / updating the solver's data).
_Step = Callable[[int, "np.ndarray | None"], tuple[Any, bool, Any, int, float]]


def _csc_batch(M: np.ndarray) -> Callable[[int], Any]:
    """Return i -> sample i of the (N, r, c) stack M as a scipy csc matrix.

    The sparsity pattern is the union of the samples' nonzeros, found once; each sample's
    matrix is its values on that pattern (an entry zero in this sample but not in another
    is kept as an explicit zero).
    """
    import scipy.sparse as sp

    _, r, c = M.shape
    cols, rows = np.nonzero(np.any(M != 0.0, axis=0).T)  # CSC order: by column, then row
    values = np.ascontiguousarray(M[:, rows, cols], dtype=float)
    indices = rows.astype(np.int32)
    indptr = np.r_[0, np.cumsum(np.bincount(cols, minlength=c))].astype(np.int32)
    return lambda i: sp.csc_matrix((values[i], indices, indptr), shape=(r, c))


def _quadprog_steps(problem: ForceProblem, settings: dict[str, Any]) -> _Step:
    """``quadprog.solve_qp`` on rows stacked once, as qpsolvers' adapter calls it.

    quadprog takes G = P, a = -q and C^T x >= b with the first ``meq`` rows equalities:
    C = -[A; G]^T, b = -[b; h]. It raises ValueError when it finds no solution (no
    native status: the phase-one verdict decides).
    """
    import quadprog

    m = problem.A.shape[1]
    P = np.eye(problem.n)
    a = -linear_cost(problem)
    C = -np.concatenate([problem.A, problem.G], axis=1).transpose(0, 2, 1)
    bb = -np.concatenate([problem.b, problem.h], axis=1)

    def step(i: int, init: np.ndarray | None) -> tuple[Any, bool, Any, int, float]:
        try:
            x, _, _, iterations, _, _ = quadprog.solve_qp(P, a[i], C[i], bb[i], m, **settings)
        except ValueError:
            return None, False, None, 0, 0.0
        return x, True, None, int(np.sum(iterations)), 0.0

    return step


def _proxqp_steps(problem: ForceProblem, settings: dict[str, Any]) -> _Step:
    """One ``proxqp.dense.QP`` for the batch: ``init`` once, ``update`` per sample.

    Each update recomputes the preconditioner (``update_preconditioner=True``), as a new
    ``init`` would; warm starts as :func:`_proxqp_solve` (``InitialGuess.WARM_START`` from
    the last solution found, otherwise the default equality-constrained guess).
    """
    from proxsuite import proxqp

    n, m, p = problem.n, problem.A.shape[1], problem.G.shape[1]
    q = linear_cost(problem)
    qp = proxqp.dense.QP(n, m, p)
    for key, value in settings.items():
        setattr(qp.settings, key, value)
    cold = qp.settings.initial_guess
    lower = np.full(p, -1e20)
    inited = False

    def step(i: int, init: np.ndarray | None) -> tuple[Any, bool, Any, int, float]:
        nonlocal inited
        t = time.perf_counter()
        qp.settings.initial_guess = cold if init is None else proxqp.InitialGuess.WARM_START
        if not inited:
            qp.init(np.eye(n), q[i], problem.A[i], problem.b[i], problem.G[i], lower,
                    problem.h[i])
            inited = True
        else:
            qp.update(g=q[i], A=problem.A[i], b=problem.b[i], C=problem.G[i], u=problem.h[i],
                      update_preconditioner=True)
        b_t = time.perf_counter() - t
        if init is None:
            qp.solve()
        else:
            qp.solve(init, None, None)
        info = qp.results.info
        ok = info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        return np.array(qp.results.x), ok, _enum_name(info.status), int(info.iter), b_t

    return step


def _piqp_steps(problem: ForceProblem, settings: dict[str, Any]) -> _Step:
    """One ``piqp.DenseSolver`` for the batch: ``setup`` once, ``update`` per sample.

    The data as qpsolvers' adapter passes it (equalities A x = b, G x <= h as the upper
    bound ``h_u``, no box); PIQP recomputes its preconditioner on update by default.
    """
    import piqp

    n = problem.n
    q = np.ascontiguousarray(linear_cost(problem), dtype=float)
    A = [np.asfortranarray(a) for a in problem.A]
    G = [np.asfortranarray(g) for g in problem.G]
    solver = piqp.DenseSolver()
    for key, value in settings.items():
        setattr(solver.settings, key, value)
    solver.settings.verbose = False
    inited = False

    def step(i: int, init: np.ndarray | None) -> tuple[Any, bool, Any, int, float]:
        nonlocal inited
        t = time.perf_counter()
        if not inited:
            solver.setup(np.eye(n), q[i], A[i], problem.b[i], G[i], None, problem.h[i],
                         None, None)
            inited = True
        else:
            solver.update(c=q[i], A=A[i], b=problem.b[i], G=G[i], h_u=problem.h[i])
        b_t = time.perf_counter() - t
        st = solver.solve()
        info = solver.result.info
        return (np.array(solver.result.x), st == piqp.PIQP_SOLVED, _enum_name(info.status),
                int(info.iter), b_t)

    return step


def _clarabel_steps(problem: ForceProblem, settings: dict[str, Any]) -> _Step:
    """``clarabel.DefaultSolver`` per sample on [A; G] (zero cone, then nonnegative cone).

    qpsolvers' adapter's data (P = I, csc); each sample's [A; G] on the union sparsity
    pattern of the batch (:func:`_csc_batch`).
    """
    import clarabel
    import scipy.sparse as sp

    n, m, p = problem.n, problem.A.shape[1], problem.G.shape[1]
    q = np.ascontiguousarray(linear_cost(problem), dtype=float)
    M = np.concatenate([problem.A, problem.G], axis=1)
    rhs = np.ascontiguousarray(np.concatenate([problem.b, problem.h], axis=1), dtype=float)
    matrix = _csc_batch(M)
    cones = [clarabel.ZeroConeT(m)] + ([clarabel.NonnegativeConeT(p)] if p else [])
    P = sp.eye(n, format="csc")
    opts = clarabel.DefaultSettings()
    opts.verbose = False
    for key, value in settings.items():
        setattr(opts, key, value)

    def step(i: int, init: np.ndarray | None) -> tuple[Any, bool, Any, int, float]:
        t = time.perf_counter()
        solver = clarabel.DefaultSolver(P, q[i], matrix(i), rhs[i], cones, opts)
        b_t = time.perf_counter() - t
        res = solver.solve()
        name = str(res.status)
        return np.array(res.x), name == "Solved", name, int(res.iterations), b_t

    return step


def _scs_steps(problem: ForceProblem, settings: dict[str, Any]) -> _Step:
    """``scs.solve`` per sample on the data qpsolvers' adapter builds.

    P = I, A = [A; G] (csc, zeros dropped), b = [b; h], the zero cone then the
    nonnegative cone; the warm start is the last solution found (``x``). SCS's
    workspace can update only b and c, and A changes from sample to sample here.
    """
    import scipy.sparse as sp
    import scs

    n, m, p = problem.n, problem.A.shape[1], problem.G.shape[1]
    q = np.ascontiguousarray(linear_cost(problem), dtype=float)
    M = np.concatenate([problem.A, problem.G], axis=1)
    rhs = np.ascontiguousarray(np.concatenate([problem.b, problem.h], axis=1), dtype=float)
    cone = {"z": m, "l": p} if p else {"z": m}
    P = sp.eye(n, format="csc")

    def step(i: int, init: np.ndarray | None) -> tuple[Any, bool, Any, int, float]:
        t = time.perf_counter()
        data: dict[str, Any] = {"P": P, "c": q[i], "A": sp.csc_matrix(M[i]), "b": rhs[i]}
        if init is not None:
            data["x"] = init
        b_t = time.perf_counter() - t
        res = scs.solve(data, cone, verbose=False, **settings)
        info = res["info"]
        return (res["x"], int(info["status_val"]) == 1, scs_.status_name(info["status_val"]),
                int(info["iter"]), b_t)

    return step


def _ecos_steps(problem: ForceProblem, settings: dict[str, Any]) -> _Step:
    """``ecos.solve`` per sample on qpsolvers' SOCP of the QP, in units of the load.

    The SOCP of ``qpsolvers.conversions.socp_from_qp`` with P = I (so L = I), stacked
    once for the batch: variables (x, t), minimise t subject to G x <= h (``l`` rows), the
    cone ||(x, (1 + q.x - t) / sqrt 2)|| <= (1 - q.x + t) / sqrt 2, i.e.
    t >= |x|^2 / 2 + q.x (``q``: n + 2 rows (q, -1) / sqrt 2, (-I, 0), (-q, 1) / sqrt 2,
    right-hand side (1 / sqrt 2, 0, 1 / sqrt 2)), and A x = b. Each sample is divided by its load
    scale s (:func:`planner.backends.ecos_.load_scale`), tolerances divided by s
    (:func:`planner.backends.ecos_.scaled_settings`), as ``_solve_generic`` sends it;
    matrices on the batch's union pattern (:func:`_csc_batch`). ECOS keeps no workspace.
    """
    import ecos

    N, n, m, p = problem.size, problem.n, problem.A.shape[1], problem.G.shape[1]
    s = np.maximum(1.0, np.maximum(np.abs(problem.b).max(axis=1, initial=0.0),
                                   np.abs(problem.h).max(axis=1, initial=0.0)))
    q = linear_cost(problem) / s[:, None]
    r = 1.0 / np.sqrt(2.0)
    G = np.zeros((N, p + n + 2, n + 1))
    G[:, :p, :n] = problem.G
    G[:, p, :n], G[:, p, n] = r * q, -r
    G[:, p + 1:p + 1 + n, :n] = -np.eye(n)
    G[:, p + n + 1, :n], G[:, p + n + 1, n] = -r * q, r
    h = np.zeros((N, p + n + 2))
    h[:, :p] = problem.h / s[:, None]
    h[:, p], h[:, p + n + 1] = r, r
    A = np.concatenate([problem.A, np.zeros((N, m, 1))], axis=2)
    b = np.ascontiguousarray(problem.b / s[:, None])
    c = np.r_[np.zeros(n), 1.0]
    G_of, A_of = _csc_batch(G), _csc_batch(A)
    dims = {"q": [n + 2], "l": p}

    def step(i: int, init: np.ndarray | None) -> tuple[Any, bool, Any, int, float]:
        t = time.perf_counter()
        s_i = float(s[i])
        opts = ecos_.scaled_settings(settings, s_i) if s_i != 1.0 else settings
        G_i, A_i = G_of(i), A_of(i)
        b_t = time.perf_counter() - t
        res = ecos.solve(c, G_i, h[i], dims, A_i, b[i], verbose=False, **opts)
        flag = int(res["info"]["exitFlag"])
        return np.asarray(res["x"][:-1]) * s_i, flag == 0, flag, int(res["info"]["iter"]), b_t

    return step


def _highs_steps(problem: ForceProblem, settings: dict[str, Any]) -> _Step:
    """One ``highspy.Highs`` and one ``HighsModel`` for the batch, refilled per sample.

    The model is the one :func:`_highs_solve` builds (:func:`_highs_model`: rows G x <= h,
    then A x = b; Hessian tril(P) = I), built once; per sample its costs, row bounds and
    matrix values (on the batch's union sparsity pattern) are replaced and it is passed
    to HiGHS again. Its model status is the native status. The time limit [s] holds per
    sample, as on a new ``Highs``.
    """
    import highspy

    N, n, p = problem.size, problem.n, problem.G.shape[1]
    q = np.ascontiguousarray(linear_cost(problem), dtype=float)
    M = np.concatenate([problem.G, problem.A], axis=1)  # rows as _highs_model stacks them
    cols, rows = np.nonzero(np.any(M != 0.0, axis=0).T)  # CSC order: by column, then row
    values = np.ascontiguousarray(M[:, rows, cols], dtype=float)
    start = np.r_[0, np.cumsum(np.bincount(cols, minlength=n))].astype(np.int32)
    inf = highspy.kHighsInf
    lower = np.ascontiguousarray(np.concatenate([np.full((N, p), -inf), problem.b], axis=1))
    upper = np.ascontiguousarray(np.concatenate([problem.h, problem.b], axis=1), dtype=float)
    model = _highs_model(highspy, np.eye(n), q[0], problem.G[0] if p else None,
                         problem.h[0] if p else None, problem.A[0], problem.b[0])
    lp = model.lp_
    lp.a_matrix_.start_, lp.a_matrix_.index_ = start, rows.astype(np.int32)
    optimal = highspy.HighsModelStatus.kOptimal
    limit = float(settings["time_limit"])  # SETTINGS["highs"] always passes one [s]
    h: Any = None

    def step(i: int, init: np.ndarray | None) -> tuple[Any, bool, Any, int, float]:
        nonlocal h
        t = time.perf_counter()
        lp.col_cost_, lp.row_lower_, lp.row_upper_ = q[i], lower[i], upper[i]
        lp.a_matrix_.value_ = values[i]
        with _quiet_first_highs("highs"):  # its banner, on first use
            if h is None:
                h = highspy.Highs()
                for key, value in settings.items():
                    h.setOptionValue(key, value)
            h.passModel(model)
            # HiGHS (< 2.0) checks time_limit against the clock of all runs of one Highs
            # (its issues 1331 and 1477): the limit is set from the clock's reading.
            h.setOptionValue("time_limit", h.getRunTime() + limit)
            b_t = time.perf_counter() - t
            h.run()
        status = h.getModelStatus()
        return (np.array(h.getSolution().col_value), status == optimal, _enum_name(status),
                max(0, h.getInfo().qp_iteration_count), b_t)

    return step


_STEPS: dict[str, Callable[[ForceProblem, dict[str, Any]], _Step]] = {
    "quadprog": _quadprog_steps,
    "proxqp": _proxqp_steps,
    "piqp": _piqp_steps,
    "clarabel": _clarabel_steps,
    "scs": _scs_steps,
    "ecos": _ecos_steps,
    "highs": _highs_steps,
}


def _proxqp_solve(prob: Any, init: np.ndarray | None, settings: dict[str, Any]) -> Any:
    """Solve a ``qpsolvers.Problem`` with proxsuite's ``proxqp.dense.QP``, all settings honoured.

    Returns a ``qpsolvers.Solution`` filled as qpsolvers' own ProxQP adapter fills it
    (``found`` only for PROXQP_SOLVED, the native ``info`` under ``extras``).
    """
    import qpsolvers
    from proxsuite import proxqp

    n = prob.P.shape[0]
    A = prob.A if prob.A is not None else np.zeros((0, n))
    b = prob.b if prob.b is not None else np.zeros(0)
    G = prob.G if prob.G is not None else np.zeros((0, n))
    h = prob.h if prob.h is not None else np.zeros(0)
    qp = proxqp.dense.QP(n, A.shape[0], G.shape[0])
    for key, value in settings.items():
        setattr(qp.settings, key, value)
    if init is not None:
        qp.settings.initial_guess = proxqp.InitialGuess.WARM_START
    t0 = time.perf_counter()
    qp.init(prob.P, prob.q, A, b, G, np.full(G.shape[0], -1e20), h)
    t1 = time.perf_counter()
    if init is not None:
        qp.solve(init, None, None)
    else:
        qp.solve()
    t2 = time.perf_counter()
    sol = qpsolvers.Solution(prob)
    sol.extras = {"info": qp.results.info}
    sol.found = qp.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
    sol.x = np.array(qp.results.x)
    sol.build_time, sol.solve_time = t1 - t0, t2 - t1
    return sol


def _highs_solve(prob: Any, settings: dict[str, Any]) -> Any:
    """Solve a ``qpsolvers.Problem`` with highspy, keeping HiGHS's model status.

    qpsolvers' HiGHS adapter drops the model status (a failed solve is only "not
    found"), and the phase-one problem that stood in for it made HiGHS's QP solver
    cycle until stopped. This builds the same model (rows G x <= h and A x = b, the
    lower triangle of P as Hessian) and returns a ``qpsolvers.Solution`` with
    ``extras["model_status"]`` (a ``highspy.HighsModelStatus``) and the QP iterations.
    """
    import highspy
    import qpsolvers

    model = _highs_model(highspy, prob.P, prob.q, prob.G, prob.h, prob.A, prob.b)
    h = highspy.Highs()
    for key, value in settings.items():
        h.setOptionValue(key, value)
    t0 = time.perf_counter()
    h.passModel(model)
    t1 = time.perf_counter()
    h.run()
    t2 = time.perf_counter()
    status = h.getModelStatus()
    sol = qpsolvers.Solution(prob)
    sol.found = status == highspy.HighsModelStatus.kOptimal
    sol.x = np.array(h.getSolution().col_value)
    sol.extras = {"model_status": status, "iterations": max(0, h.getInfo().qp_iteration_count)}
    sol.build_time, sol.solve_time = t1 - t0, t2 - t1
    return sol


def _highs_model(highspy: Any, P: np.ndarray, q: np.ndarray, G: np.ndarray | None,
                 h: np.ndarray | None, A: np.ndarray | None, b: np.ndarray | None) -> Any:
    """Return the ``highspy.HighsModel`` of a QP: rows G x <= h and A x = b, tril(P) as Hessian."""
    import scipy.sparse as spa

    inf = highspy.kHighsInf
    n = P.shape[0]
    rows = [m for m in (G, A) if m is not None]
    lower: list[np.ndarray] = []
    upper: list[np.ndarray] = []
    if G is not None and h is not None:
        lower.append(np.full(G.shape[0], -inf))
        upper.append(h)
    if A is not None and b is not None:
        lower.append(b)
        upper.append(b)
    M = spa.csc_matrix(np.vstack(rows)) if rows else spa.csc_matrix((0, n))
    model = highspy.HighsModel()
    lp = model.lp_
    lp.num_col_, lp.num_row_ = n, M.shape[0]
    lp.col_cost_ = np.asarray(q, dtype=float)
    lp.col_lower_, lp.col_upper_ = np.full(n, -inf), np.full(n, inf)
    lp.row_lower_ = np.concatenate(lower) if lower else np.zeros(0)
    lp.row_upper_ = np.concatenate(upper) if upper else np.zeros(0)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = M.indptr, M.indices, M.data
    lp.a_matrix_.num_row_, lp.a_matrix_.num_col_ = M.shape
    H = spa.tril(spa.csc_matrix(P), format="csc")
    model.hessian_.dim_ = n
    model.hessian_.start_, model.hessian_.index_, model.hessian_.value_ = H.indptr, H.indices, H.data
    return model


_HIGHS_GREETED = False


@contextlib.contextmanager
def _quiet_first_highs(solver: str) -> Iterator[None]:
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
