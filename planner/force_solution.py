"""The solution type every backend returns: :class:`ForceSolution`."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.status import STATUS_DTYPE, Status


def status_array(statuses: Iterable[Status | str | None]) -> np.ndarray:
    """Return statuses as a fixed-width string array; an unset one (None) is ``failed``."""
    return np.asarray([Status.failed.value if s is None else getattr(s, "value", s)
                       for s in statuses], dtype=STATUS_DTYPE)


@dataclass
class ForceSolution:
    """What a backend returns for a :class:`~planner.force_problem.ForceProblem` batch.

    Attributes
    ----------
    x : numpy.ndarray
        (N, n) stacked contact forces [N], NaN where no solution was found.
    status : numpy.ndarray
        (N,) :class:`~planner.status.Status` values as fixed-width strings (a list of
        statuses is converted).
    iterations : numpy.ndarray
        (N,) solver iterations per sample.
    build_time_s, solve_time_s : float
        Time to build the problem and time in the solver [s].
    solver, solver_version : str
        The solver package and the versions involved.
    extras : dict
        Raw solver information (residuals reused by the plan, lambda intervals, ...).
    """

    x: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    build_time_s: float
    solve_time_s: float
    solver: str
    solver_version: str
    extras: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Hold the statuses as a fixed-width string array."""
        self.status = np.asarray(self.status).astype(STATUS_DTYPE, copy=False)

    def infeasible(self) -> np.ndarray:
        """Return the (N,) mask of samples reported infeasible (accurately or not)."""
        return np.isin(self.status, [Status.infeasible.value, Status.infeasible_inaccurate.value])
