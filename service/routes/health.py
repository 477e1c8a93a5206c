"""GET /healthz (the process is alive) and GET /readyz (the solver packages are imported)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Request
from pydantic import BaseModel, Field

from service.errors import ServiceError, responses

router = APIRouter(tags=["health"])


class Health(BaseModel):
    status: Literal["ok"] = Field("ok", description="Always ok: the process answers.")


class Readiness(BaseModel):
    status: Literal["ready"] = Field("ready", description="The solver packages are imported.")
    backends: int = Field(..., description="Number of installed backends.")


@router.get("/healthz", operation_id="getHealth", summary="Liveness", response_model=Health,
            responses=responses(500))
async def healthz() -> Health:
    return Health()


@router.get(
    "/readyz", operation_id="getReadiness", summary="Readiness: the solvers are imported",
    response_model=Readiness,
    responses=responses(500, 503),
)
async def readyz(request: Request) -> Readiness:
    count = getattr(request.app.state, "backend_count", None)
    if count is None:
        raise ServiceError(503, "not_ready", "still importing the solver packages",
                           headers={"Retry-After": "1"})
    return Readiness(backends=count)
