"""What every force-allocation backend provides, and the shape of a settings table."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Self

import numpy as np

from planner.errors import PlannerError, ProblemError, SolverError
from planner.force_problem import ForceProblem, residuals
from planner.force_solution import ForceSolution
from planner.models import BackendOptions
from planner.status import Status

DEFAULT_TOL = 1e-9


@dataclass(frozen=True)
class Capabilities:
    """What a backend can solve.

    Attributes
    ----------
    qp : bool
        Quadratic objective with linear cones.
    socp : bool
        Exact second-order cones (3D friction, Eq. (16)).
    batched : bool
        All samples in one problem.
    warm_start : bool
        Starts each sample from the previous answer.
    linear_cost : bool
        Takes a linear cost ``q`` (the elastic problem of :mod:`planner.diagnosis`).
    objectives : frozenset of str
        The allocation objectives of :mod:`planner.objectives` it solves: ``min_norm``
        and ``max_margin`` need only the minimum-norm problem; ``weighted`` needs the
        linear cost.
    """

    qp: bool = True
    socp: bool = False
    batched: bool = False
    warm_start: bool = False
    linear_cost: bool = True
    objectives: frozenset[str] = frozenset({"min_norm", "max_margin", "weighted"})


@dataclass(frozen=True)
class SolverSettings:
    """A solver's own option names for our :class:`~planner.models.BackendOptions`.

    Attributes
    ----------
    tolerance : tuple of str
        Options set to the tolerance (never below ``tolerance_floor``).
    max_iterations : tuple of (str, int) or None
        The iteration-limit option and its value when none is requested.
    time_limit : str or None
        The time-limit option [s].
    fixed : dict
        Options always passed.
    via : dict
        Extra options for one interface (``"cvxpy"``, ``"qpsolvers"``, ``"native"``).
    tolerance_floor : float
        Smallest tolerance the solver can meet.
    """

    tolerance: tuple[str, ...] = ()
    max_iterations: tuple[str, int] | None = None
    time_limit: str | None = None
    fixed: Mapping[str, Any] = field(default_factory=dict)
    via: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    tolerance_floor: float = 0.0

    def build(self, tol: float, options: BackendOptions, interface: str) -> dict[str, Any]:
        """Return the keyword options for one solve through ``interface``."""
        s: dict[str, Any] = {name: max(tol, self.tolerance_floor) for name in self.tolerance}
        s.update(self.fixed)
        s.update(self.via.get(interface, {}))
        if self.max_iterations is not None:
            name, default = self.max_iterations
            s[name] = options.max_iterations or default
        if self.time_limit is not None and options.time_limit_s:
            s[self.time_limit] = options.time_limit_s
        return s


def lookup_status(table: Mapping[Any, Status], native: Any, solver: str) -> Status:
    """Map a native status through a backend's ``STATUS_MAP``; an unknown one is an error.

    Raises
    ------
    SolverError
        The solver reported a status its table does not list.
    """
    try:
        return table[native]
    except KeyError:
        raise SolverError(f"{solver} returned the undocumented status {native!r}") from None


class Backend:
    """A solver family's adapter: maps ForceProblem -> ForceSolution and native statuses.

    Subclasses set ``name``, ``solver``, ``capabilities`` and implement
    :meth:`_solve`. Native exceptions never leave :meth:`solve`.
    """

    name: str = ""
    solver: str = ""
    capabilities: Capabilities = Capabilities()

    def version(self) -> str:
        """Versions of the packages the backend drives."""
        return "unknown"

    def solve(self, problem: ForceProblem, options: BackendOptions | None = None) -> ForceSolution:
        """Solve every sample of ``problem``.

        Raises
        ------
        ProblemError
            Cones or a linear cost the backend cannot take, or non-finite data.
        SolverError
            The solver failed in a way that is not a status.
        """
        options = options or BackendOptions()
        if problem.has_soc and not self.capabilities.socp:
            raise ProblemError(
                "backend", f"{self.name} cannot solve second-order cones; build with cone='pyramid'"
            )
        if problem.q is not None and not self.capabilities.linear_cost:
            raise ProblemError("backend", f"{self.name} cannot take a linear cost")
        for name in ("A", "b", "G", "h", "C", "c", "q"):
            value = getattr(problem, name)
            if value is not None and not np.all(np.isfinite(value)):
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

    def supports(self, dim: int, contacts: int, objective: str = "min_norm") -> str | None:
        """Return why this backend cannot solve such a problem, or None if it can.

        Parameters
        ----------
        dim : int
            2 (planar) or 3 (spatial).
        contacts : int
            Number of contacts l.
        objective : str
            An objective name of :mod:`planner.objectives`.
        """
        if objective not in self.capabilities.objectives:
            return (f"{self.name} does not take the objective {objective!r} (it takes "
                    f"{', '.join(sorted(self.capabilities.objectives))})")
        return None

    def _solve(self, problem: ForceProblem, options: BackendOptions) -> ForceSolution:
        raise NotImplementedError

    @staticmethod
    def tol(options: BackendOptions) -> float:
        """Return the requested tolerance, or the default 1e-9."""
        return options.tolerance or DEFAULT_TOL


def linear_cost(problem: ForceProblem) -> np.ndarray:
    """Return the (N, n) linear cost of the problem (zeros when it has none)."""
    return np.zeros((problem.size, problem.n)) if problem.q is None else problem.q


def accuracy_status(problem: ForceProblem, x: np.ndarray, tol: float,
                    res: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Optimal if the returned x meets balance and cones to a tolerance scaled by the load.

    Used by backends whose native status says only "found": an answer that
    misses the constraints by more than 1e3 tol (relative to the load) is
    reported inaccurate, never optimal. ``res`` passes residuals already computed.
    """
    bal, viol = residuals(problem, np.nan_to_num(x)) if res is None else res
    scale = 1.0 + np.abs(problem.b).max(axis=1) + np.abs(problem.h).max(axis=1, initial=0.0)
    ok = np.all(np.isfinite(x), axis=1) & (bal <= 1e3 * tol * scale) & (viol <= 1e3 * tol * scale)
    return np.where(ok, Status.optimal.value, Status.inaccurate.value)


class Timer:
    """Accumulates wall time over ``with`` blocks [s]."""

    def __init__(self) -> None:
        self.total = 0.0
        self._t = 0.0

    def __enter__(self) -> Self:
        """Start timing."""
        self._t = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        """Add the time since entry to the total."""
        self.total += time.perf_counter() - self._t
