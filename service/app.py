"""The FastAPI application: :func:`create_app` builds it from :class:`~service.settings.Settings`.

Routers, one per resource (``service/routes``): ``/v1/plans``, ``/v1/allocations``,
``/v1/comparisons``, ``/v1/backends``, ``/healthz``, ``/readyz``. Request and
response models are the planner's. Errors have one shape (:mod:`service.errors`).

Infeasibility is answered with **200**: the request is well formed and the
answer is a result, as in the Python API and the CLI: ``status`` is
``infeasible`` and ``diagnosis`` names the (first) infeasible sample, the
binding contact and constraint and by how much it is violated. A 4xx would
make the HTTP entry point drift from the other two, and would throw away the
feasible samples of a plan.
"""

from __future__ import annotations

import threading
from contextlib import asynccontextmanager
from importlib.metadata import PackageNotFoundError, version

from fastapi import FastAPI

from service import errors
from service.body_limit import BodyLimitMiddleware
from service.routes import allocations, backends, comparisons, health, plans, viewer
from service.settings import Settings

DESCRIPTION = """\
Contact-location planning and critical-contact-force allocation for two-arm manipulation
with rolling contacts (Paljug, Yun, Kumar 1992), over HTTP.

SI units and radians everywhere (m, kg, s, N, N m, rad); each field's unit is in its
description. World frame x right, y up. Errors have one shape,
`{"error": {"code", "message", "field", "details"}}`; a physically infeasible request is
answered 200 with `status: "infeasible"` and a `diagnosis`.
"""


def _version() -> str:
    try:
        return version("rolling-contacts")
    except PackageNotFoundError:  # pragma: no cover - not installed
        return "0.0.0"


def warm_up(app: FastAPI) -> None:
    """Import every solver package (the backend registry); /readyz answers 200 afterwards."""
    from planner.backends import available_backends

    app.state.backend_count = len(available_backends())


@asynccontextmanager
async def _lifespan(app: FastAPI):
    threading.Thread(target=warm_up, args=(app,), name="warm-up", daemon=True).start()
    yield


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the service with ``settings`` (default: from the environment)."""
    settings = settings or Settings()
    app = FastAPI(
        title="rolling-contacts",
        version=_version(),
        summary="Rolling-contact planning and force allocation (Paljug, Yun, Kumar 1992)",
        description=DESCRIPTION,
        lifespan=_lifespan,
    )
    app.state.settings = settings
    app.state.backend_count = None
    app.state.limiter = None
    errors.install(app)
    app.add_middleware(BodyLimitMiddleware, max_body_bytes=settings.max_body_bytes)
    for module in (plans, allocations, comparisons, backends, health, viewer):
        app.include_router(module.router)
    return app


app = create_app()
