"""Validate request bodies strictly from the JSON text, as the OpenAPI document says, once.

FastAPI validates a parsed body in pydantic's lax mode, which would accept
``"warm_start": 0`` or ``"mass": "0.43"``, which the spec forbids. The
dependency :func:`strict_json` validates the raw body first with
``model_validate_json(strict=True)`` (JSON arrays still become tuples, strings
enums, integers floats; NaN and Infinity are rejected by the models'
``allow_inf_nan=False``), and raises ``RequestValidationError`` so the error
has the usual shape and field path. Any other exception from a validator is a
bug and stays a 500.

A route annotates its body with :func:`reuse_strict` ``(Model)``: the same model
for FastAPI and the OpenAPI document, but FastAPI's own (lax) validation hands
back the model the strict check has just built instead of validating the body
a second time (the models' validators are a good part of a cheap request's
work in the server process).
"""

from __future__ import annotations

import contextvars
from collections.abc import Callable
from typing import Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError, ValidatorFunctionWrapHandler, WrapValidator

# The body the strict check validated, for this request's task (FastAPI solves the route's
# dependencies before its body, in the same task).
_checked: contextvars.ContextVar[BaseModel | None] = contextvars.ContextVar(
    "rolling_contacts_strict_body", default=None)


def strict_json(model: type[BaseModel]) -> Callable:
    """Make a FastAPI dependency that validates the request body strictly as ``model``."""

    async def check(request: Request) -> None:
        body = await request.body()  # cached: FastAPI's own parsing reuses it
        try:
            checked = model.model_validate_json(body, strict=True)
        except ValidationError as exc:
            raise RequestValidationError(
                [{**e, "loc": ("body", *e["loc"])} for e in exc.errors(include_url=False)]
            ) from None
        _checked.set(checked)

    return check


def reuse_strict(model: type[BaseModel]) -> WrapValidator:
    """Annotate a body of type ``model``: its validation returns the strict check's model.

    Used as ``Annotated[Model, reuse_strict(Model), Body(...)]``; without a strict check
    of a ``model`` body in this request, the body is validated as usual.
    """

    def reuse(value: Any, handler: ValidatorFunctionWrapHandler) -> Any:
        checked = _checked.get()
        if type(checked) is model:
            _checked.set(None)
            return checked
        return handler(value)

    return WrapValidator(reuse)
