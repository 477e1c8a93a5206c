"""POST /v1/comparisons: one plan or allocation request on several backends."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Depends, Request, Response

from planner.models import ComparisonReport, ComparisonRequest
from service.errors import SOLVE_RESPONSES
from service.limits import admit_comparison
from service.routes.examples import COMPARISON_EXAMPLES
from service.solve import pools_or_503, run_solve
from service.strict import reuse_strict, strict_json

router = APIRouter(prefix="/v1", tags=["comparisons"])


@router.post(
    "/comparisons",
    operation_id="createComparison",
    summary="Run one plan or allocation request on a list of backends",
    response_model=ComparisonReport,
    dependencies=[Depends(strict_json(ComparisonRequest))],
    responses={200: {"description": (
        "Per backend: status, build and solve time, iterations, largest force deviation "
        "from the reference, residuals; a backend that gave no answer says why in `error`."
    )}, **SOLVE_RESPONSES},
)
async def create_comparison(
    request: Request,
    body: Annotated[ComparisonRequest, reuse_strict(ComparisonRequest), Body(openapi_examples=COMPARISON_EXAMPLES)],
) -> Response:
    """Compare backends: the contact planning is done once, each solves the same problem."""
    pools_or_503(request)
    state = request.app.state
    cost_class = admit_comparison(body, state.settings, state.backend_names)
    return await run_solve(request, cost_class, "compare", body)
