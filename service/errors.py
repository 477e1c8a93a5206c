"""Every error the service sends, in one shape, mapped from planner and HTTP errors in one place.

The shape (:class:`ErrorResponse`)::

    {"error": {"code": "invalid_input", "message": "object.mass: must be greater than 0",
               "field": "object.mass", "details": [{"field": ..., "message": ..., "type": ...}]}}

``field`` is the dotted path of the offending request field (``null`` when the
error is not about one field); ``details`` lists every validation error, the
first of which is the one in ``message``.

| status | code | when |
|---|---|---|
| 404 | ``not_found`` | no such path |
| 405 | ``method_not_allowed`` | wrong method (the ``Allow`` header lists the right ones) |
| 413 | ``body_too_large`` | body over ``ROLLING_CONTACTS_MAX_BODY_BYTES`` |
| 408 | ``request_timeout`` | headers or body not received within the header / body timeout |
| 413 | ``too_many_samples`` | trajectory over ``ROLLING_CONTACTS_MAX_SAMPLES`` |
| 413 | ``too_many_contacts`` | allocation over ``ROLLING_CONTACTS_MAX_CONTACTS`` |
| 413 | ``too_many_backends`` | comparison over ``ROLLING_CONTACTS_MAX_COMPARISON_BACKENDS`` |
| 413 | ``too_costly`` | estimated work (samples x backend cost) over ``ROLLING_CONTACTS_MAX_COST`` |
| 431 | ``headers_too_large`` | request line and headers over ``ROLLING_CONTACTS_MAX_HEADER_BYTES`` |
| 422 | ``invalid_input`` | a field is missing, of the wrong type, out of range, NaN or Infinity, ... |
| 422 | ``malformed_json`` | the body is not JSON |
| 422 | ``unknown_backend`` | backend unknown or not installed (the message names the installed ones) |
| 500 | ``solver_error`` / ``internal_error`` | a solver or the service failed: a bug, please report it |
| 503 | ``not_ready`` | the solver processes are still starting (``Retry-After``) |
| 503 | ``overloaded`` | the queue of the request's cost class is full (``Retry-After``) |
| 504 | ``solver_time_limit`` | over ``ROLLING_CONTACTS_SOLVER_TIME_LIMIT_S``; the solver process is killed |

Only :class:`planner.errors.PlannerError` subclasses are 4xx; any other
exception is a bug, logged with its traceback and answered 500
``internal_error`` with ``Connection: close``. Every string echoed from the
request is truncated (:func:`clip`).

A physically infeasible request is not an error: it gets 200 and the result
carries ``status: "infeasible"`` and a ``diagnosis`` (see :mod:`service.app`).
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from planner.errors import PlannerError, field_path
from service.error_fields import planner_error_fields

log = logging.getLogger("service")


class ErrorDetail(BaseModel):
    """One problem with the request."""

    model_config = ConfigDict(extra="forbid")

    field: str | None = Field(None, description="Dotted path of the request field, if any.")
    message: str = Field(..., description="What is wrong, for a person.")
    type: str = Field(..., description="Machine-readable kind (pydantic's error type or ours).")


class ErrorBody(BaseModel):
    """What went wrong."""

    model_config = ConfigDict(extra="forbid")

    code: str = Field(
        ...,
        description=(
            "Stable machine-readable code: not_found, method_not_allowed, request_timeout, "
            "headers_too_large, body_too_large, too_many_samples, too_many_contacts, too_many_backends, too_costly, "
            "invalid_input, malformed_json, unknown_backend, solver_error, internal_error, "
            "not_ready, overloaded, solver_time_limit."
        ),
    )
    message: str = Field(..., description="A sentence for a person, naming the field.")
    field: str | None = Field(None, description="Dotted path of the offending field, if any.")
    details: list[ErrorDetail] = Field(
        default_factory=list, description="Every problem found (validation errors)."
    )


class ErrorResponse(BaseModel):
    """The one error shape of the service."""

    model_config = ConfigDict(extra="forbid")

    error: ErrorBody = Field(..., description="What went wrong.")


class ServiceError(Exception):
    """An error the service answers with a status code and an :class:`ErrorBody`."""

    def __init__(self, status: int, code: str, message: str, field: str | None = None,
                 headers: dict[str, str] | None = None):
        super().__init__(message)
        self.status, self.code, self.message, self.field = status, code, message, field
        self.headers = headers


MAX_ECHO = 200  # characters of a request string (a field path, a backend name) echoed back
MAX_MESSAGE = 1000


def clip(text: str | None, limit: int = MAX_ECHO) -> str | None:
    """``text`` cut to ``limit`` characters, saying how long it was."""
    if text is None or len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


def error_document(code: str, message: str, field: str | None = None,
                   details: list[dict] | None = None) -> dict[str, Any]:
    """Build the one error shape as a JSON-ready dict; strings from the request are clipped."""
    details = [{**d, "field": clip(d.get("field")),
                "message": clip(d.get("message"), MAX_MESSAGE)} for d in (details or [])[:20]]
    return {"error": {"code": code, "message": clip(message, MAX_MESSAGE), "field": clip(field),
                      "details": details}}


def error_response(status: int, code: str, message: str, field: str | None = None,
                   details: list[dict] | None = None, headers: dict[str, str] | None = None
                   ) -> JSONResponse:
    """Build a response in the one error shape; strings from the request are clipped."""
    body = error_document(code, message, field, details)
    if status >= 500 and status != 503 and status != 504:
        headers = {**(headers or {}), "Connection": "close"}
    return JSONResponse(body, status_code=status, headers=headers)


# Responses each operation declares in the OpenAPI (every status the service can send).
_DESCRIPTIONS = {
    404: "No such path.",
    405: "Method not allowed on this path.",
    406: "The `Accept` header names no plan format the service writes (application/json, "
         "application/x-npz, application/vnd.apache.arrow.stream); not_acceptable.",
    413: "Over a configured limit, named in the message (body_too_large, too_many_samples, "
         "too_many_contacts, too_many_backends, too_costly).",
    422: "Invalid input (invalid_input, malformed_json, unknown_backend), "
         "with the field path when there is one.",
    500: "A solver or the service failed on a valid request (solver_error, internal_error): "
         "a bug, please report the request. Sent with `Connection: close`.",
    503: "Not ready (not_ready: the solver processes are starting) or overloaded (overloaded: "
         "the queue of this request's cost class is full); retry after `Retry-After` seconds.",
    504: "Longer than the solver time limit, queue included (solver_time_limit); the work "
         "was stopped.",
}


def responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` entries in the error shape for the given status codes."""
    return {s: {"model": ErrorResponse, "description": _DESCRIPTIONS[s]} for s in statuses}


SOLVE_RESPONSES = responses(413, 422, 500, 503, 504)


# ----------------------------------------------------------------------------- validation errors

_FRIENDLY = {
    "finite_number": "must be a finite number (NaN and Infinity are not JSON numbers)",
    "missing": "is required",
    "extra_forbidden": "is not a known field",
}


def _path(loc: tuple | list) -> str:
    """Return the dotted field path of a request-body error (the planner's one rule)."""
    return field_path(loc[1:] if loc and loc[0] == "body" else loc)


def _detail(err: dict) -> dict:
    """One pydantic error as an :class:`ErrorDetail` dict, the message naming its field."""
    field, kind = _path(err.get("loc", ())), err.get("type", "invalid")
    msg = str(err.get("msg", "invalid"))
    if kind == "json_invalid":
        ctx, loc = err.get("ctx") or {}, tuple(err.get("loc", ()))
        where = f" at character {loc[-1]}" if loc and isinstance(loc[-1], int) else ""
        return {"field": None, "type": kind,
                "message": f"body is not valid JSON: {ctx.get('error', msg)}{where}"}
    if kind == "value_error":
        # The planner's model validators say "name: what", name relative to the model.
        msg = msg.removeprefix("Value error, ")
        head, sep, rest = msg.partition(": ")
        if sep and head.replace("_", "").replace(".", "").isalnum() and " " not in head:
            field = f"{field}.{head}" if field else head
            msg = rest
    elif kind in _FRIENDLY:
        msg = _FRIENDLY[kind]
    else:
        msg = msg[:1].lower() + msg[1:]
    return {"field": field or None, "type": kind,
            "message": f"{field}: {msg}" if field else msg}


def validation_response(errors: list[dict]) -> JSONResponse:
    """Answer pydantic validation errors: 422 naming the first field, all in ``details``."""
    details = [_detail(e) for e in errors] or [
        {"field": None, "type": "invalid", "message": "invalid request"}]
    first = details[0]
    code = "malformed_json" if first["type"] == "json_invalid" else "invalid_input"
    extra = f" (and {len(details) - 1} more)" if len(details) > 1 else ""
    return error_response(422, code, first["message"] + extra, first["field"], details)


# ----------------------------------------------------------------------------- handlers

_HTTP_CODES = {404: "not_found", 405: "method_not_allowed", 413: "body_too_large"}


def install(app: FastAPI) -> None:
    """Register the handlers that turn every error into the one shape."""

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        return validation_response(list(exc.errors()))

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        if exc.status_code == 400:  # FastAPI could not read the body (e.g. not UTF-8)
            cause = exc.__cause__
            why = f" ({type(cause).__name__}: {cause})" if cause else ""
            message = f"body is not valid JSON{why}"
            return error_response(422, "malformed_json", message, details=[
                {"field": None, "type": "json_invalid", "message": message}])
        code = _HTTP_CODES.get(exc.status_code, "http_error")
        message = str(exc.detail)
        if exc.status_code == 413:
            limit = request.app.state.settings.max_body_bytes
            message = f"request body is over the limit of {limit} bytes"
        elif exc.status_code == 404:
            message = f"no such path: {request.url.path}"
        elif exc.status_code == 405:
            message = f"method {request.method} not allowed on {request.url.path}"
        return error_response(exc.status_code, code, message,
                              headers=getattr(exc, "headers", None))

    @app.exception_handler(ServiceError)
    async def _service(request: Request, exc: ServiceError):
        details = [{"field": exc.field, "type": exc.code, "message": exc.message}]
        return error_response(exc.status, exc.code, exc.message, exc.field, details,
                              headers=exc.headers)

    @app.exception_handler(PlannerError)
    async def _planner(request: Request, exc: PlannerError):
        return planner_error_response(exc)

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception):
        log.exception("internal error on %s %s", request.method, request.url.path)
        return error_response(500, "internal_error",
                              f"internal error ({type(exc).__name__}); please report this request")


def fields_response(status: int, code: str, message: str, field: str | None) -> JSONResponse:
    """Build the error response of a :func:`planner_error_fields` answer."""
    if status >= 500:
        log.error("%s: %s", code, message)
    kind = {"invalid_input": "problem_error"}.get(code, code)
    return error_response(status, code, message, field,
                          [{"field": field, "type": kind, "message": message}])


def planner_error_response(exc: PlannerError) -> JSONResponse:
    """Answer a planner error raised in the server process."""
    return fields_response(*planner_error_fields(exc))
