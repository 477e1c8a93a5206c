"""GET /v1/backends: the installed force-allocation backends and what each can solve."""

from __future__ import annotations

from fastapi import APIRouter, Request

from planner.models import BackendDescription
from service.errors import responses
from service.solve import pools_or_503

router = APIRouter(prefix="/v1", tags=["backends"])


@router.get(
    "/backends",
    operation_id="listBackends",
    summary="List the installed backends and what each can solve",
    response_model=list[BackendDescription],
    responses=responses(500, 503),
)
async def list_backends(request: Request) -> list[BackendDescription]:
    """List the backends, the reference (closed-form) first; names are what `backend` takes.

    Described by the solver processes when they start (the server process imports no
    solver package): 503 ``not_ready`` until then.
    """
    pools_or_503(request)
    return [BackendDescription(**b) for b in request.app.state.backends]
