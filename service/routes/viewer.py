"""GET /viewer: a self-contained page that plans and plays a grasp in the browser.

The page (``service/static/viewer``: plain HTML, CSS and JavaScript, no CDN, no build
step) POSTs the paper's request to ``/v1/plans`` itself, or takes a plan or request file
dropped on it, and plays the plan: arms, palms, ball, contacts, forces and friction cones
as ``rolling-contacts animate`` draws them, a time slider, play/pause, plots of phi1,
phi2, f_cc and the friction angles linked to the slider, and the sample status at the
cursor. Its assets and the example request are served under ``/viewer/`` (not in the
API schema: they are part of the page).
"""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse

from planner.paper import paper_request
from service.errors import ServiceError, responses

router = APIRouter(tags=["viewer"])

STATIC = Path(__file__).resolve().parents[1] / "static" / "viewer"
ASSETS = {"viewer.js": "text/javascript; charset=utf-8", "viewer.css": "text/css; charset=utf-8"}


@router.get(
    "/viewer",
    operation_id="getViewer",
    summary="Plan viewer: a page that plans the paper's scenario and plays it",
    response_class=HTMLResponse,
    responses={200: {"description": "The viewer page (HTML, works offline).",
                     "content": {"text/html": {"schema": {"type": "string"}}}},
               **responses(500)},
)
async def viewer() -> HTMLResponse:
    """Serve the plan viewer page.

    Open it in a browser; drop a plan JSON (``rolling-contacts plan -o``) or a plan
    request on the page to play it instead of the paper's scenario.
    """
    return HTMLResponse((STATIC / "index.html").read_text(encoding="utf-8"))


@router.get("/viewer/paper-request.json", include_in_schema=False)
async def viewer_paper_request() -> JSONResponse:
    """Serve the paper's plan request, which the page plans on load."""
    return JSONResponse(paper_request())


@router.get("/viewer/{name}", include_in_schema=False)
async def viewer_asset(name: str) -> FileResponse:
    """Serve one of the page's own scripts or style sheets (no CDN)."""
    if name not in ASSETS:
        raise ServiceError(404, "not_found", f"no viewer asset {name!r}")
    return FileResponse(STATIC / name, media_type=ASSETS[name])
