"""GET /v1/backends: the installed force-allocation backends and what each can solve."""

from __future__ import annotations

from fastapi import APIRouter

from planner.backends import available_backends, get_backend
from planner.models import BackendDescription
from service.errors import responses

router = APIRouter(prefix="/v1", tags=["backends"])


def describe_backends() -> list[BackendDescription]:
    out = []
    for name in available_backends():
        be = get_backend(name)
        c = be.capabilities
        out.append(BackendDescription(
            name=name, solver=be.solver, solver_version=be.version(), qp=c.qp, socp=c.socp,
            batched=c.batched, warm_start=c.warm_start,
        ))
    return out


@router.get(
    "/backends",
    operation_id="listBackends",
    summary="List the installed backends and what each can solve",
    response_model=list[BackendDescription],
    responses=responses(500),
)
def list_backends() -> list[BackendDescription]:
    """The reference (closed-form) first. Names are what `backend` fields accept."""
    return describe_backends()
