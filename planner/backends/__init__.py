"""Registry of force-allocation backends, filled by guarded imports.

A backend whose package is missing is simply absent; asking for it raises
:class:`planner.errors.SolverNotFound`, which names the installed ones.

Names: ``closed-form``; ``cvxpy:CLARABEL``, ``cvxpy:OSQP``, ``cvxpy:SCS``,
``cvxpy:ECOS``; ``qpsolvers:NAME`` for each solver qpsolvers finds;
``batched:osqp``, ``batched:clarabel``.
"""

from __future__ import annotations

from functools import lru_cache

from planner.backends.base import Backend, Capabilities
from planner.errors import SolverNotFound

__all__ = ["Backend", "Capabilities", "available_backends", "default_backend", "get_backend"]


@lru_cache(maxsize=1)
def _registry() -> dict[str, Backend]:
    reg: dict[str, Backend] = {}
    from planner.backends.closed_form import ClosedForm

    reg[ClosedForm.name] = ClosedForm()
    try:
        import cvxpy as cp

        from planner.backends.cvxpy_ import SOLVERS, CvxpyBackend

        installed = set(cp.installed_solvers())
        for s in SOLVERS:
            if s in installed:
                reg[f"cvxpy:{s}"] = CvxpyBackend(s)
    except ImportError:  # pragma: no cover - cvxpy is a dependency
        pass
    try:
        import qpsolvers

        from planner.backends.qpsolvers_ import QpsolversBackend

        for s in sorted(qpsolvers.available_solvers):
            reg[f"qpsolvers:{s}"] = QpsolversBackend(s)
    except ImportError:  # pragma: no cover
        pass
    try:
        import osqp  # noqa: F401

        from planner.backends.batched import BatchedOSQP

        reg[BatchedOSQP.name] = BatchedOSQP()
    except ImportError:  # pragma: no cover
        pass
    try:
        import clarabel  # noqa: F401

        from planner.backends.batched import BatchedClarabel

        reg[BatchedClarabel.name] = BatchedClarabel()
    except ImportError:  # pragma: no cover
        pass
    return reg


def available_backends() -> list[str]:
    """Names of the installed backends, the reference first."""
    return list(_registry())


def get_backend(name: str) -> Backend:
    """Return the backend called ``name``.

    Raises
    ------
    SolverNotFound
        No such backend is installed; the error names the installed ones.
    """
    reg = _registry()
    if name not in reg:
        raise SolverNotFound(name, list(reg))
    return reg[name]


def default_backend(dim: int, contacts: int, objective: str = "min_norm") -> str:
    """Return the first installed backend (in registry order, the reference first) that can solve it.

    ``closed-form`` for planar two-contact problems, ``cvxpy:CLARABEL`` otherwise.

    Raises
    ------
    SolverNotFound
        No installed backend can solve such a problem.
    """
    for name, be in _registry().items():
        if be.supports(dim, contacts, objective) is None:
            return name
    raise SolverNotFound(f"any backend for {contacts} contacts in {dim}D ({objective})",
                         list(_registry()))
