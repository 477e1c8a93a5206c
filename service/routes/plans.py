"""POST /v1/plans: contact-location planning along a trajectory (Section 4, Eqs. (29)-(35))."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Depends, Request, Response

from planner.encoding import ARROW_MEDIA_TYPE, JSON_MEDIA_TYPE, NPZ_MEDIA_TYPE
from planner.models import Plan, PlanRequest
from service.errors import SOLVE_RESPONSES, ServiceError, responses
from service.limits import admit_plan
from service.routes.examples import PLAN_EXAMPLES
from service.solve import pools_or_503, run_solve
from service.strict import reuse_strict, strict_json

router = APIRouter(prefix="/v1", tags=["plans"])

# The plan formats, by media type: the worker job that writes each.
PLAN_FORMATS = {JSON_MEDIA_TYPE: "plan", NPZ_MEDIA_TYPE: "plan:npz", ARROW_MEDIA_TYPE: "plan:arrow"}
_BINARY = {"schema": {"type": "string", "format": "binary"}}


def negotiate(accept: str | None) -> str:
    """Pick the plan's media type from an ``Accept`` header (RFC 9110 section 12.5.1).

    The highest-weighted supported type wins; ``*/*``, ``application/*`` and no header
    mean JSON; ties go to the order the client listed. None acceptable is a 406.
    """
    if not accept or not accept.strip():
        return JSON_MEDIA_TYPE
    best, best_q = None, 0.0
    for item in accept.split(",")[:32]:
        kind, *params = (p.strip() for p in item.split(";"))
        q = 1.0
        for param in params:
            name, _, value = param.partition("=")
            if name.strip().lower() == "q":
                try:
                    q = float(value)
                except ValueError:
                    q = 0.0
        kind = kind.lower()
        match = JSON_MEDIA_TYPE if kind in ("*/*", "application/*") else kind
        if match in PLAN_FORMATS and q > best_q:
            best, best_q = match, q
    if best is None:
        raise ServiceError(406, "not_acceptable",
                           f"Accept: {accept[:200]!r} names no plan format; use one of "
                           f"{', '.join(PLAN_FORMATS)}", field="Accept")
    return best


@router.post(
    "/plans",
    operation_id="createPlan",
    summary="Plan palm orientations, contacts and forces along an object trajectory",
    response_model=Plan,
    dependencies=[Depends(strict_json(PlanRequest))],
    responses={200: {"description": (
        "The plan: per-sample columns and solver metadata. A physically infeasible request "
        "is a result, not an error: 200 with `status` infeasible, `sample_status` per sample "
        "and a `diagnosis` naming the sample, contact, constraint and violation. "
        "By `Accept`: JSON (default), `application/x-npz` (one array per column plus a "
        "`__meta__` JSON member; `numpy.load`) or `application/vnd.apache.arrow.stream` "
        "(one record batch, vectors as fixed-size lists, metadata under the schema key "
        "`rolling_contacts.meta`), with the same columns and dtypes; gzip on "
        "`Accept-Encoding: gzip`. A plan over 256 KB is streamed while the solver process "
        "encodes it (`Transfer-Encoding: chunked`, no `Content-Length`); if the stream "
        "cannot finish (the time limit, a solver process that died) the connection ends "
        "without the final chunk, an error for the client, never a truncated plan."
    ), "content": {NPZ_MEDIA_TYPE: _BINARY, ARROW_MEDIA_TYPE: _BINARY}},
        **responses(406), **SOLVE_RESPONSES},
)
async def create_plan(
    request: Request,
    body: Annotated[PlanRequest, reuse_strict(PlanRequest), Body(openapi_examples=PLAN_EXAMPLES)],
) -> Response:
    """Plan contacts and forces along the trajectory.

    Per sample: the resultant f_r, m_r (Eqs. (29)-(30)), the contact locations that centre
    each force in its friction cone with f_cc = f_cc^d (Eqs. (31)-(34)), the palm orientations
    phi1, phi2 and their derivatives, and the forces from the chosen backend (Eqs. (15)-(20)).
    """
    media_type = negotiate(request.headers.get("accept"))
    pools_or_503(request)
    state = request.app.state
    cost_class = admit_plan(body, state.settings, state.backend_names)
    # Encoded in the solver process with orjson (dump_plan_json), not jsonable_encoder.
    return await run_solve(request, cost_class, PLAN_FORMATS[media_type], body, media_type)
