"""GET /healthz (the process is alive) and GET /readyz (the solver packages are imported)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Request
from pydantic import BaseModel, Field

from service.errors import ServiceError, responses

router = APIRouter(tags=["health"])


class Health(BaseModel):
    """Liveness."""

    status: Literal["ok"] = Field(default="ok", description="Always ok: the process answers.")


class Readiness(BaseModel):
    """Readiness and the state of the solver pools."""

    status: Literal["ready"] = Field(default="ready", description="The solver processes are up.")
    backends: int = Field(..., description="Number of installed backends.")
    pools: dict[str, dict[str, int]] = Field(
        ..., description="Per cost class (small, large): workers, busy workers, queued requests."
    )


@router.get("/healthz", operation_id="getHealth", summary="Liveness", response_model=Health,
            responses=responses(500))
async def healthz() -> Health:
    """Answer 200 while the process lives (the event loop is free)."""
    return Health()


@router.get(
    "/readyz", operation_id="getReadiness", summary="Readiness: the solver processes are up",
    response_model=Readiness,
    responses=responses(500, 503),
)
async def readyz(request: Request) -> Readiness:
    """200 once the solver processes are up, 503 ``not_ready`` before."""
    state = request.app.state
    if not state.ready:
        raise ServiceError(503, "not_ready", "the solver processes are still starting",
                           headers={"Retry-After": "1"})
    return Readiness(backends=len(state.backends),
                     pools={name: pool.stats() for name, pool in state.pools.items()})
