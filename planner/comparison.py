"""Compare force-allocation backends on one plan or allocation request.

The contact planning (steps 1-3 of :mod:`planner.planning`) is done once; each
backend then solves the same :class:`~planner.allocation.ForceProblem`, and
its forces are measured against the reference backend's. Backends that only
take linear cones get the inscribed pyramid in 3D (the reference, if conic,
keeps the exact cone), so their deviation there includes the pyramid's
conservatism.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from planner import objectives
from planner.allocation import problem_from_request
from planner.backends import Backend, available_backends, default_backend, get_backend
from planner.errors import PlannerError, ProblemError
from planner.force_problem import ForceProblem, residuals
from planner.force_solution import ForceSolution
from planner.models import (
    AllocationRequest,
    BackendComparison,
    ComparisonReport,
    ComparisonRequest,
    PlanRequest,
    as_request,
)
from planner.status import Status

# progress(stage, index, total, seconds): called with seconds=None when a stage starts and
# with its wall time [s] when it ends; stage 0 is the shared contact plan and ForceProblem
Progress = Callable[[str, int, int, float | None], None]
SHARED_STAGE = "contact plan + ForceProblem"


def compare(request: Any, *, backends: list[str] | None = None, reference: str | None = None,
            progress: Progress | None = None) -> ComparisonReport:
    """Run a plan or allocation request on several backends.

    Parameters
    ----------
    request : ComparisonRequest, PlanRequest, AllocationRequest or dict
        What to solve.
    backends : list of str, optional
        Names to run (default: the request's list, else every installed backend).
        Unknown names raise :class:`~planner.errors.SolverNotFound`.
    reference : str, optional
        Backend the others are measured against (default: the first installed backend
        that can solve the problem kind and objective, :func:`planner.backends.default_backend`:
        ``closed-form`` for planar two-contact problems, ``cvxpy:CLARABEL`` otherwise). If
        it fails, its row says why and no deviations are reported.
    progress : callable, optional
        ``progress(stage, index, total, seconds)``, called as each stage starts
        (``seconds=None``) and ends (its wall time [s]): stage 0 builds the shared
        problem (for a plan request, the contact plan and the ForceProblem, which no
        backend row includes), then one stage per backend.
    """
    if isinstance(request, dict) and ("plan" in request or "allocation" in request):
        request = as_request(ComparisonRequest, request)
    if isinstance(request, ComparisonRequest):
        backends = backends or request.backends
        reference = reference or request.reference
        inner: PlanRequest | AllocationRequest | None = (
            request.plan if request.plan is not None else request.allocation)
        if inner is None:  # the model's validator refuses this; say so if it ever changes
            raise ProblemError("plan", "give exactly one of `plan` or `allocation`")
    elif isinstance(request, dict):
        inner = as_request(AllocationRequest if "contacts" in request else PlanRequest, request)
    elif isinstance(request, (PlanRequest, AllocationRequest)):
        inner = request
    else:
        raise ProblemError("request", f"expected a plan, allocation or comparison request, "
                                      f"got {type(request).__name__}")
    names = list(backends) if backends else available_backends()
    for name in names:
        get_backend(name)  # raises SolverNotFound naming the installed ones

    def report(stage: str, index: int, seconds: float | None) -> None:
        if progress is not None:  # the total counts the reference once it is known
            progress(stage, index, len(set(names) | {reference} - {None}) + 1, seconds)

    report(SHARED_STAGE, 0, None)
    t_shared = time.perf_counter()
    if isinstance(inner, PlanRequest):
        from planner.planning import prepare

        options = inner.backend_options
        ctx = prepare(inner)
        problems: dict[str, ForceProblem] = {"exact": ctx.problem}
    else:
        options = inner.backend_options
        problems = {}
    report(SHARED_STAGE, 0, time.perf_counter() - t_shared)
    objective = inner.objective
    dim = 2 if isinstance(inner, PlanRequest) else len(inner.force)  # plans are planar pairs
    count = 2 if isinstance(inner, PlanRequest) else len(inner.contacts)
    if reference is None:  # the first installed backend that can solve this kind of problem
        reference = default_backend(dim, count, objective.kind)
    get_backend(reference)

    def problem_for(backend: Backend) -> ForceProblem:
        if not isinstance(inner, AllocationRequest):
            return problems["exact"]
        key = "exact" if (len(inner.force) == 2 or backend.capabilities.socp) else "pyramid"
        if key not in problems:
            problems[key] = problem_from_request(inner, backend)
        return problems[key]

    rows = []
    ref_sol: ForceSolution | None = None
    for index, name in enumerate([reference] + [n for n in names if n != reference], start=1):
        be = get_backend(name)
        report(name, index, None)
        t_backend = time.perf_counter()
        try:  # the reference too: a backend that fails is a row saying so, never a crash
            reason = be.supports(dim, count, objective.kind)
            if reason is not None:
                raise ProblemError("backends", reason)
            prob = problem_for(be)
            sol = objectives.solve(be, prob, objective, options)
        except PlannerError as exc:
            report(name, index, time.perf_counter() - t_backend)
            rows.append(BackendComparison(
                name=name, status=Status.failed, build_time_s=0.0, solve_time_s=0.0,
                iterations=0, max_balance_residual=0.0, max_cone_violation=0.0, error=str(exc),
            ))
            continue
        report(name, index, time.perf_counter() - t_backend)
        if name == reference:
            ref_sol = sol
        found = np.all(np.isfinite(sol.x), axis=1)
        dev = None
        if ref_sol is not None and ref_sol.x.shape == sol.x.shape:
            both = found & np.all(np.isfinite(ref_sol.x), axis=1)
            dev = float(np.abs(sol.x[both] - ref_sol.x[both]).max()) if both.any() else None
        bal, viol = residuals(prob, np.where(found[:, None], sol.x, 0.0))
        rows.append(BackendComparison(
            name=name, status=Status.worst(set(sol.status.tolist())), build_time_s=sol.build_time_s,
            solve_time_s=sol.solve_time_s, iterations=int(np.sum(sol.iterations)),
            max_force_deviation_n=dev,
            max_balance_residual=float(bal[found].max()) if found.any() else 0.0,
            max_cone_violation=float(viol[found].max()) if found.any() else 0.0,
        ))
    return ComparisonReport(reference=reference, backends=rows)

