"""Validate request bodies strictly from the JSON text, as the OpenAPI document says.

FastAPI validates a parsed body in pydantic's lax mode, which would accept
``"warm_start": 0`` or ``"mass": "0.43"``, which the spec forbids. This
dependency validates the raw body first with ``model_validate_json(strict=True)``
(JSON arrays still become tuples, strings enums, integers floats; NaN and
Infinity are rejected by the models' ``allow_inf_nan=False``), and raises
``RequestValidationError`` so the error has the usual shape and field path.
Any other exception from a validator is a bug and stays a 500.
"""

from __future__ import annotations

from collections.abc import Callable

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError


def strict_json(model: type[BaseModel]) -> Callable:
    """Make a FastAPI dependency that validates the request body strictly as ``model``."""

    async def check(request: Request) -> None:
        body = await request.body()  # cached: FastAPI's own parsing reuses it
        try:
            model.model_validate_json(body, strict=True)
        except ValidationError as exc:
            raise RequestValidationError(
                [{**e, "loc": ("body", *e["loc"])} for e in exc.errors(include_url=False)]
            ) from None

    return check
