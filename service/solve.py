"""Run CPU-bound planner calls off the event loop, bounded in number and in time.

Each call runs in a worker thread (``anyio.to_thread.run_sync``) under a
capacity limiter of ``max_concurrent_solves`` threads, inside
``anyio.fail_after(solver_time_limit_s)``. Past the limit the request gets 504
``solver_time_limit`` at once; the thread itself cannot be interrupted, so it
is abandoned and finishes in the background (Python threads cannot be killed),
its result discarded. The limit counts the time spent queued for a thread.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import anyio
import anyio.to_thread
from fastapi import Request

from planner.errors import PlannerError
from service.errors import ServiceError, log

T = TypeVar("T")


def _guarded(fn: Callable[[], T]) -> Callable[[], T]:
    """Numerical failures inside the planner on a schema-valid request are bad input (422).

    The planner raises :class:`PlannerError` for what it checks; a numpy or scipy
    ``ValueError``/``ArithmeticError`` (``LinAlgError: SVD did not converge`` for a
    5e-324 m ellipse) means the numbers were degenerate. It is answered 422
    ``degenerate_input`` and logged with its traceback, so the planner can learn to
    reject it by name. Anything else stays a 500: a bug.
    """

    def call() -> T:
        try:
            return fn()
        except PlannerError:
            raise
        except (ArithmeticError, ValueError) as exc:
            log.warning("degenerate input: %s: %s", type(exc).__name__, exc, exc_info=True)
            raise ServiceError(
                422, "degenerate_input",
                f"the planner could not compute this request ({type(exc).__name__}: {exc}); "
                "a size, mass or other number is too small, too large or degenerate",
            ) from exc

    return call


def _limiter(request: Request) -> anyio.CapacityLimiter:
    state = request.app.state
    if getattr(state, "limiter", None) is None:  # created inside the event loop
        state.limiter = anyio.CapacityLimiter(state.settings.max_concurrent_solves)
    return state.limiter


async def run_solve(request: Request, fn: Callable[[], T]) -> T:
    """``fn()`` in a worker thread; 504 ``solver_time_limit`` if it takes too long."""
    limit = request.app.state.settings.solver_time_limit_s
    try:
        with anyio.fail_after(limit):
            return await anyio.to_thread.run_sync(
                _guarded(fn), abandon_on_cancel=True, limiter=_limiter(request)
            )
    except TimeoutError:
        raise ServiceError(
            504, "solver_time_limit",
            f"the solve took longer than the solver time limit of {limit:g} s "
            "(ROLLING_CONTACTS_SOLVER_TIME_LIMIT_S); shorten the trajectory or pick a faster "
            "backend",
        ) from None
