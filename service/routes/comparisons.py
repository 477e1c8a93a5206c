"""POST /v1/comparisons: one plan or allocation request on several backends."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Depends, Request

from planner import compare
from planner.models import ComparisonReport, ComparisonRequest
from service.errors import SOLVE_RESPONSES
from service.limits import check_backend, check_samples
from service.routes.examples import COMPARISON_EXAMPLES
from service.solve import run_solve
from service.strict import strict_json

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
    body: Annotated[ComparisonRequest, Body(openapi_examples=COMPARISON_EXAMPLES)],
) -> ComparisonReport:
    """The contact planning is done once; every backend solves the same force problem."""
    if body.plan is not None:
        check_samples(body.plan, request.app.state.settings, "plan.trajectory")
    check_backend(body.reference, "reference")
    for k, name in enumerate(body.backends or []):
        check_backend(name, f"backends.{k}")
    return await run_solve(request, lambda: compare(body))
