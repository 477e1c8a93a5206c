"""The HTTP status, code, message and field of a planner error, without importing FastAPI.

The solver processes map the :class:`planner.errors.PlannerError` a request raised
to these fields and send them to the server (:mod:`service.worker`), which builds
the error response (:func:`service.errors.fields_response`). Kept apart from
:mod:`service.errors`, which imports FastAPI, so the forkserver that preloads the
worker does not import the web framework no solver process uses.
"""

from __future__ import annotations

from planner.errors import PlannerError, ProblemError, SolverError, SolverNotFound


def planner_error_fields(exc: PlannerError) -> tuple[int, str, str, str | None]:
    """(status, code, message, field) of a planner error.

    ProblemError and SolverNotFound are bad input (422); SolverError is ours (500).
    """
    if isinstance(exc, SolverNotFound):
        return 422, "unknown_backend", str(exc), "backend"
    if isinstance(exc, ProblemError):
        message = f"{exc.field}: {exc.message}" if exc.field else exc.message
        return 422, "invalid_input", message, exc.field or None
    if isinstance(exc, SolverError):
        return 500, "solver_error", str(exc), None
    return 422, "invalid_input", str(exc), None
