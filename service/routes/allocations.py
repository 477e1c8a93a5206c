"""POST /v1/allocations: contact forces at one instant (Section 3.1, Eqs. (15)-(20))."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Depends, Request, Response

from planner.models import AllocationRequest, AllocationResult
from service.errors import SOLVE_RESPONSES
from service.limits import admit_allocation
from service.routes.examples import ALLOCATION_EXAMPLES
from service.solve import pools_or_503, run_solve
from service.strict import reuse_strict, strict_json

router = APIRouter(prefix="/v1", tags=["allocations"])


@router.post(
    "/allocations",
    operation_id="createAllocation",
    summary="Allocate contact forces with friction cones at one instant",
    response_model=AllocationResult,
    dependencies=[Depends(strict_json(AllocationRequest))],
    responses={200: {"description": (
        "Forces, status and residuals. An infeasible request is a result, not an error: "
        "200 with `status` infeasible and a `diagnosis` naming the binding contact and "
        "constraint and by how much it is violated."
    )}, **SOLVE_RESPONSES},
)
async def create_allocation(
    request: Request,
    body: Annotated[AllocationRequest, reuse_strict(AllocationRequest), Body(openapi_examples=ALLOCATION_EXAMPLES)],
) -> Response:
    """Allocate minimum-norm contact forces that balance the wrench (Eqs. (29)-(30)).

    The forces lie inside the friction cones (Eqs. (15)-(16)), with f_cc >= f_cc^d for
    two contacts (Eq. (19)).
    """
    pools_or_503(request)
    state = request.app.state
    cost_class = admit_allocation(body, state.settings, state.backend_names)
    return await run_solve(request, cost_class, "allocate", body)
