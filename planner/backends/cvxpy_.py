"""``cvxpy:SOLVER``: a parameterised cvxpy problem, built once, re-solved per sample.

The problem data enter as cvxpy Parameters (DPP), so cvxpy canonicalises once
and each re-solve only refills the numbers. cvxpy maps the solver's status to
its own; :data:`STATUS_MAP` maps cvxpy's documented statuses
(``cvxpy.settings``) to ours. cvxpy raises ``SolverError`` for its
``solver_error`` status (Clarabel's ``NumericalError``, for one), which is
``numerical_error`` here as it is through the native interfaces.

Thin path (the default): the parameterised problem is kept per problem structure
(shapes and whether there is a linear cost) and per thread, so a second ``solve`` on
the same structure neither rebuilds nor recanonicalises it; per sample it only sets
the Parameters' values and calls ``Problem.solve`` (cvxpy's own per-solve floor:
parameter checks, ``apply_parameters`` and the solver's interface; measured in
bench/bench_backends.py), and the accuracy check runs once for the batch. The first
sample of every batch starts cold (``warm_start=False``), as on a new problem.
``CvxpyBackend(solver, thin=False)`` builds a new problem per ``solve`` and checks
each sample as it goes (the reference of tests/planner/test_thin_cvxpy.py).
"""

from __future__ import annotations

import importlib.metadata as md
import threading
import time
from collections import OrderedDict
from typing import Any

import numpy as np

from planner.backends import clarabel_, ecos_, osqp_, scs_
from planner.backends.base import (
    Backend,
    Capabilities,
    SolverSettings,
    accuracy_status,
    lookup_status,
)
from planner.force_problem import ForceProblem
from planner.force_solution import ForceSolution, status_array
from planner.models import BackendOptions
from planner.status import Status

STATUS_MAP: dict[str, Status] = {
    "optimal": Status.optimal,
    "optimal_inaccurate": Status.inaccurate,
    "infeasible": Status.infeasible,
    "infeasible_inaccurate": Status.infeasible_inaccurate,
    # 1/2 |x|^2 is bounded below, so "unbounded" is a numerical artefact and
    # "infeasible or unbounded" can only be infeasible.
    "unbounded": Status.failed,
    "unbounded_inaccurate": Status.failed,
    "infeasible_or_unbounded": Status.infeasible_inaccurate,
    "user_limit": Status.max_iterations,  # cvxpy's one status for iteration and time limits
    "solver_error": Status.numerical_error,
}

# name: (socp, warm_start, package, settings table)
SOLVERS: dict[str, tuple[bool, bool, str, SolverSettings]] = {
    "CLARABEL": (True, False, "clarabel", clarabel_.SETTINGS),
    "OSQP": (False, True, "osqp", osqp_.SETTINGS),
    "SCS": (True, True, "scs", scs_.SETTINGS),
    "ECOS": (True, False, "ecos", ecos_.SETTINGS),
}


# Parameterised problems kept per thread (see the module docstring): the last 32 structures
# (a mixed sweep of 2-8 contacts in 2D and 3D has 17; each re-canonicalisation costs ~10 ms,
# bench/bench_cvxpy_thin.py).
CACHED_STRUCTURES = 32



def _assign(param: Any, value: np.ndarray) -> None:
    """Set a Parameter's value as ``param.value = value`` does, without re-checking it.

    The setter converts the value to float64 (a float64 array is kept as it is), checks
    its shape, and projects it onto the Parameter's attributes to see that it lies on
    them: 25 us a Parameter, and a sample sets up to 21 (bench/bench_cvxpy_thin.py).
    The Parameters built here have no attributes (no sign, PSD, diagonal or sparsity),
    so that projection is the identity and its check cannot fail. The conversion and the
    shape check are done here; ``save_value`` stores the array, as the setter does.
    """
    value = np.asarray(value, dtype=np.float64)
    if value.shape != param.shape:
        raise ValueError(f"{param.name()}: shape {value.shape}, expected {param.shape}")
    param.save_value(value)


def _split_first_solve(prob: Any, dt: float, build: float, solve: float) -> tuple[float, float]:
    """Add the first ``prob.solve`` of a new problem (``dt`` [s]) to build and solve time.

    cvxpy canonicalises a parameterised problem on its first solve: that part
    (``prob.compilation_time``, as cvxpy measures it) is build time, the rest of the
    call (the solver and the unpacking of its answer) solve time.
    """
    compile_s = min(max(float(prob.compilation_time or 0.0), 0.0), dt)
    return build + compile_s, solve + dt - compile_s

class CvxpyBackend(Backend):
    """One cvxpy solver, re-solving a parameterised problem per sample."""

    def __init__(self, solver: str, thin: bool = True) -> None:
        """``thin=False`` builds a new problem per solve and checks sample by sample."""
        import cvxpy as cp

        self._cp = cp
        self.thin = thin
        self.solver_name = solver
        self.name = f"cvxpy:{solver}"
        self.solver = f"cvxpy+{solver.lower()}"
        socp, warm, self._package, self._settings = SOLVERS[solver]
        self.capabilities = Capabilities(qp=True, socp=socp, batched=False, warm_start=warm)
        self._local = threading.local()
        self._version: str | None = None

    def version(self) -> str:
        """Versions of cvxpy and the solver package (read once: 2 ms per metadata read)."""
        if self._version is None:
            self._version = (f"cvxpy {self._cp.__version__}, {self._package} "
                             f"{md.version(self._package)}")
        return self._version

    def _build(self, problem: ForceProblem) -> tuple[Any, ...]:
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
        objective = 0.5 * cp.sum_squares(x)
        q = None
        if problem.q is not None:
            q = cp.Parameter(n)
            objective = objective + q @ x
        prob = cp.Problem(cp.Minimize(objective), cons)
        return prob, x, A, b, G, h, Cs, cs, q

    def _cached_build(self, problem: ForceProblem) -> tuple[tuple[Any, ...], bool]:
        """Return this thread's parameterised problem for the structure, and whether it is new."""
        key = (problem.A.shape[1:], problem.G.shape[1], problem.C.shape[1], problem.q is None)
        cache: OrderedDict[Any, tuple[Any, ...]] | None = getattr(self._local, "problems", None)
        if cache is None:
            cache = self._local.problems = OrderedDict()
        if key in cache:
            cache.move_to_end(key)
            return cache[key], False
        built = cache[key] = self._build(problem)
        if len(cache) > CACHED_STRUCTURES:
            cache.popitem(last=False)
        return built, True

    def _solve(self, problem: ForceProblem, options: BackendOptions) -> ForceSolution:
        if not self.thin:
            return self._solve_generic(problem, options)
        cp = self._cp
        t0 = time.perf_counter()
        (prob, x, A, b, G, h, Cs, cs, q), new = self._cached_build(problem)
        tol = self.tol(options)
        settings = self._settings.build(tol, options, "cvxpy")
        N, n = problem.size, problem.n
        # ECOS solves in units of the load, x = s y (ecos_.load_scale); the others s = 1.
        if self.solver_name == "ECOS":
            s = np.maximum(1.0, np.maximum(np.abs(problem.b).max(axis=1, initial=0.0),
                                           np.abs(problem.h).max(axis=1, initial=0.0)))
        else:
            s = np.ones(N)
        bs, hs = problem.b / s[:, None], problem.h / s[:, None]
        qs = None if problem.q is None else problem.q / s[:, None]
        warm = options.warm_start and self.capabilities.warm_start
        out = np.full((N, n), np.nan)
        status = np.empty(N, dtype=object)
        found = np.zeros(N, dtype=bool)
        iters = np.zeros(N, dtype=int)
        build = time.perf_counter() - t0
        solve = 0.0
        for i in range(N):
            s_i = float(s[i])
            _assign(A, problem.A[i])
            _assign(b, bs[i])
            if G is not None:
                _assign(G, problem.G[i])
                _assign(h, hs[i])
            for k in range(len(Cs)):
                _assign(Cs[k], problem.C[i, k])
                _assign(cs[k], problem.c[i, k])
            if q is not None and qs is not None:
                _assign(q, qs[i])
            t = time.perf_counter()
            try:
                # the first sample of a batch starts cold, as on a new problem
                prob.solve(solver=self.solver_name, warm_start=warm and i > 0,
                           **(ecos_.scaled_settings(settings, s_i) if s_i != 1.0 else settings))
                st = lookup_status(STATUS_MAP, prob.status, self.name)
            except cp.SolverError:  # cvxpy's "solver_error" status, raised
                st = STATUS_MAP["solver_error"]
            dt = time.perf_counter() - t
            if i == 0 and new:  # the first solve canonicalises the parameterised problem
                build, solve = _split_first_solve(prob, dt, build, solve)
            else:
                solve += dt
            stats = prob.solver_stats
            iters[i] = int(stats.num_iters or 0) if stats is not None else 0
            status[i] = st.value
            if st in (Status.optimal, Status.inaccurate) and x.value is not None:
                out[i] = x.value * s_i
                found[i] = st is Status.optimal
        if found.any():  # "optimal" is checked for accuracy, once for the batch
            status[found] = accuracy_status(problem, out, tol)[found]
        return ForceSolution(out, status_array(status), iters, build, solve, self.solver,
                             self.version())

    def _solve_generic(self, problem: ForceProblem, options: BackendOptions) -> ForceSolution:
        """Solve on a new parameterised problem, each sample checked as it is solved."""
        cp = self._cp
        t0 = time.perf_counter()
        prob, x, A, b, G, h, Cs, cs, q = self._build(problem)
        build = time.perf_counter() - t0
        settings = self._settings.build(self.tol(options), options, "cvxpy")
        N, n = problem.size, problem.n
        out = np.full((N, n), np.nan)
        status: list[Status] = []
        iters = np.zeros(N, dtype=int)
        solve = 0.0
        for i in range(N):
            # ECOS solves in units of the load, x = s y (ecos_.load_scale); the others s = 1.
            s_i = (ecos_.load_scale(problem.b[i], problem.h[i]) if self.solver_name == "ECOS"
                   else 1.0)
            A.value, b.value = problem.A[i], problem.b[i] / s_i
            if G is not None:
                G.value, h.value = problem.G[i], problem.h[i] / s_i
            for k in range(len(Cs)):
                Cs[k].value, cs[k].value = problem.C[i, k], problem.c[i, k]
            if q is not None and problem.q is not None:
                q.value = problem.q[i] / s_i
            t = time.perf_counter()
            try:
                prob.solve(solver=self.solver_name, warm_start=options.warm_start and
                           self.capabilities.warm_start,
                           **(ecos_.scaled_settings(settings, s_i) if s_i != 1.0 else settings))
                st = lookup_status(STATUS_MAP, prob.status, self.name)
            except cp.SolverError:  # cvxpy's "solver_error" status, raised
                st = STATUS_MAP["solver_error"]
            dt = time.perf_counter() - t
            if i == 0:  # the first solve canonicalises the parameterised problem: build time
                build, solve = _split_first_solve(prob, dt, build, solve)
            else:
                solve += dt
            stats = prob.solver_stats
            iters[i] = int(stats.num_iters or 0) if stats is not None else 0
            if st in (Status.optimal, Status.inaccurate) and x.value is not None:
                out[i] = x.value * s_i
                if st is Status.optimal:
                    st = Status(accuracy_status(problem.sample(i), out[i:i + 1], self.tol(options))[0])
            status.append(st)
        return ForceSolution(out, status_array(status), iters, build, solve, self.solver, self.version())
