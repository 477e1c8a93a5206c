"""What every force-allocation backend provides."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planner.allocation import ForceProblem, ForceSolution
from planner.models import BackendOptions, Status

DEFAULT_TOL = 1e-9


@dataclass(frozen=True)
class Capabilities:
    qp: bool = True  # quadratic objective, linear cones
    socp: bool = False  # exact second-order cones (3D friction)
    batched: bool = False  # all samples in one problem
    warm_start: bool = False


class Backend:
    """A solver family's adapter: maps ForceProblem -> ForceSolution and native statuses.

    Subclasses set ``name``, ``solver``, ``capabilities`` and implement
    :meth:`_solve`. Native exceptions never leave :meth:`solve`.
    """

    name: str = ""
    solver: str = ""
    capabilities: Capabilities = Capabilities()

    def version(self) -> str:
        return "unknown"

    def solve(self, problem: ForceProblem, options: BackendOptions | None = None) -> ForceSolution:
        from planner.errors import PlannerError, ProblemError, SolverError

        options = options or BackendOptions()
        if problem.has_soc and not self.capabilities.socp:
            raise ProblemError(
                "backend", f"{self.name} cannot solve second-order cones; build with cone='pyramid'"
            )
        for name in ("A", "b", "G", "h", "C", "c"):
            if not np.all(np.isfinite(getattr(problem, name))):
                raise ProblemError(name, "problem data must be finite")
        try:
            sol = self._solve(problem, options)
        except PlannerError:
            raise
        except Exception as exc:  # native solver errors never leak
            raise SolverError(f"{self.name} failed: {exc}") from exc
        bad = np.zeros(problem.size, dtype=bool)
        if problem.infeasible_equalities is not None:
            # The balance rows were inconsistent (dropped as dependent by build_problem):
            # no force can meet them, whatever the solver made of the rest.
            bad |= problem.infeasible_equalities > 0
        if problem.degenerate is not None:  # placeholder samples: see build_problem
            bad |= problem.degenerate
        sol.x[bad] = np.nan
        sol.status[bad] = Status.infeasible.value
        return sol

    def _solve(self, problem: ForceProblem, options: BackendOptions) -> ForceSolution:
        raise NotImplementedError

    @staticmethod
    def tol(options: BackendOptions) -> float:
        return options.tolerance or DEFAULT_TOL


def accuracy_status(problem: ForceProblem, x: np.ndarray, tol: float,
                    res: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Optimal if the returned x meets balance and cones to a tolerance scaled by the load.

    Used by backends whose native status says only "found": an answer that
    misses the constraints by more than 1e3 tol (relative to the load) is
    reported inaccurate, never optimal. ``res`` passes residuals already computed.
    """
    from planner.allocation import residuals

    bal, viol = residuals(problem, np.nan_to_num(x)) if res is None else res
    scale = 1.0 + np.abs(problem.b).max(axis=1) + np.abs(problem.h).max(axis=1, initial=0.0)
    ok = np.all(np.isfinite(x), axis=1) & (bal <= 1e3 * tol * scale) & (viol <= 1e3 * tol * scale)
    return np.where(ok, Status.optimal.value, Status.inaccurate.value)


def status_from_word(native: str) -> Status:
    """Map a solver's native status word (OSQP, Clarabel, ECOS, SCS, proxqp, piqp) to ours.

    Order matters: "primal infeasible inaccurate" / "AlmostPrimalInfeasible" are
    infeasible_inaccurate, "solved inaccurate" / "close to optimal" inaccurate, never optimal.
    """
    w = native.lower().replace("_", " ")
    infeasible = "infeasible" in w and "dual" not in w
    rough = "inaccurate" in w or "almost" in w or "close to optimal" in w
    if infeasible:
        return Status.infeasible_inaccurate if rough else Status.infeasible
    if rough:
        return Status.inaccurate
    if w in ("solved", "optimal") or w.endswith(" solved") and "not" not in w:
        return Status.optimal
    if "iteration" in w or "max iter" in w:
        return Status.max_iterations
    if "time" in w:
        return Status.time_limit
    return Status.failed


class Timer:
    def __init__(self):
        self.total = 0.0

    def __enter__(self):
        self._t = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.total += time.perf_counter() - self._t
