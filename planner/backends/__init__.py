"""Registry of force-allocation backends, loaded one family at a time.

A backend whose package is missing is simply absent; asking for it raises
:class:`planner.errors.SolverNotFound`, which names the installed ones.

Names: ``closed-form``; ``cvxpy:CLARABEL``, ``cvxpy:OSQP``, ``cvxpy:SCS``,
``cvxpy:ECOS``; ``qpsolvers:NAME`` for each solver qpsolvers finds;
``batched:osqp``, ``batched:clarabel``.

A family (the part of the name before ``:``) is loaded when one of its backends
is first asked for, so ``get_backend("closed-form")`` imports no solver
package: whether a package is installed is first asked of
:func:`importlib.util.find_spec`, which reads no module. cvxpy and qpsolvers
are imported when their family is first used (their own lists of usable
solvers decide the names); the batched solvers' packages when they first
solve. :func:`available_backends` loads every family, so it lists exactly the
backends that work.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from importlib.util import find_spec

from planner.backends.base import Backend, Capabilities
from planner.errors import SolverNotFound

__all__ = ["Backend", "Capabilities", "available_backends", "default_backend", "get_backend"]


def _installed(package: str) -> bool:
    """Whether ``package`` can be imported, without importing it."""
    try:
        return find_spec(package) is not None
    except (ImportError, ValueError):  # pragma: no cover - a broken installation
        return False


def _closed_form() -> dict[str, Backend]:
    from planner.backends.closed_form import ClosedForm

    return {ClosedForm.name: ClosedForm()}


def _cvxpy() -> dict[str, Backend]:
    if not _installed("cvxpy"):  # pragma: no cover - cvxpy is a dependency
        return {}
    import cvxpy as cp

    from planner.backends.cvxpy_ import SOLVERS, CvxpyBackend

    installed = set(cp.installed_solvers())
    return {f"cvxpy:{s}": CvxpyBackend(s) for s in SOLVERS if s in installed}


def _qpsolvers() -> dict[str, Backend]:
    if not _installed("qpsolvers"):  # pragma: no cover - qpsolvers is a dependency
        return {}
    import qpsolvers

    from planner.backends.qpsolvers_ import QpsolversBackend

    return {f"qpsolvers:{s}": QpsolversBackend(s) for s in sorted(qpsolvers.available_solvers)}


def _batched() -> dict[str, Backend]:
    from planner.backends.batched import BatchedClarabel, BatchedOSQP

    return {cls.name: cls() for cls, package in ((BatchedOSQP, "osqp"),
                                                 (BatchedClarabel, "clarabel"))
            if _installed(package)}


# family (the name before ":") -> loader, in the order the backends are listed
_FAMILIES: dict[str, Callable[[], dict[str, Backend]]] = {
    "closed-form": _closed_form, "cvxpy": _cvxpy, "qpsolvers": _qpsolvers, "batched": _batched,
}


@cache
def _family(key: str) -> dict[str, Backend]:
    return _FAMILIES[key]()


def available_backends() -> list[str]:
    """Names of the installed backends, the reference first (loads every family)."""
    return [name for key in _FAMILIES for name in _family(key)]


def get_backend(name: str) -> Backend:
    """Return the backend called ``name``, loading only its family.

    Raises
    ------
    SolverNotFound
        No such backend is installed; the error names the installed ones.
    """
    key = name.split(":", 1)[0]
    if key in _FAMILIES and name in (family := _family(key)):
        return family[name]
    raise SolverNotFound(name, available_backends())


def default_backend(dim: int, contacts: int, objective: str = "min_norm") -> str:
    """Return the first installed backend (in registry order, the reference first) that can solve it.

    ``closed-form`` for planar two-contact problems, ``cvxpy:CLARABEL`` otherwise. Families
    are loaded in order and only as far as needed.

    Raises
    ------
    SolverNotFound
        No installed backend can solve such a problem.
    """
    for key in _FAMILIES:
        for name, be in _family(key).items():
            if be.supports(dim, contacts, objective) is None:
                return name
    raise SolverNotFound(f"any backend for {contacts} contacts in {dim}D ({objective})",
                         available_backends())
