"""POST /v1/plans: contact-location planning along a trajectory (Section 4, Eqs. (29)-(35))."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Depends, Request, Response

from planner.models import Plan, PlanRequest
from service.errors import SOLVE_RESPONSES
from service.limits import admit_plan
from service.routes.examples import PLAN_EXAMPLES
from service.solve import pools_or_503, run_solve
from service.strict import strict_json

router = APIRouter(prefix="/v1", tags=["plans"])


@router.post(
    "/plans",
    operation_id="createPlan",
    summary="Plan palm orientations, contacts and forces along an object trajectory",
    response_model=Plan,
    dependencies=[Depends(strict_json(PlanRequest))],
    responses={200: {"description": (
        "The plan: per-sample columns and solver metadata. A physically infeasible request "
        "is a result, not an error: 200 with `status` infeasible, `sample_status` per sample "
        "and a `diagnosis` naming the sample, contact, constraint and violation."
    )}, **SOLVE_RESPONSES},
)
async def create_plan(
    request: Request,
    body: Annotated[PlanRequest, Body(openapi_examples=PLAN_EXAMPLES)],
) -> Response:
    """Plan contacts and forces along the trajectory.

    Per sample: the resultant f_r, m_r (Eqs. (29)-(30)), the contact locations that centre
    each force in its friction cone with f_cc = f_cc^d (Eqs. (31)-(34)), the palm orientations
    phi1, phi2 and their derivatives, and the forces from the chosen backend (Eqs. (15)-(20)).
    """
    pools_or_503(request)
    state = request.app.state
    cost_class = admit_plan(body, state.settings, state.backend_names)
    # Encoded in the solver process with orjson (dump_plan_json), not jsonable_encoder.
    return await run_solve(request, cost_class, "plan", body)
