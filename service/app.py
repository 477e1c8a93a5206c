"""The FastAPI application: :func:`create_app` builds it from :class:`~service.settings.Settings`.

Routers, one per resource (``service/routes``): ``/v1/plans``, ``/v1/allocations``,
``/v1/comparisons``, ``/v1/backends``, ``/healthz``, ``/readyz``; the docs at
``/docs`` and ``/redoc`` are served offline (:mod:`service.docs`). Request and
response models are the planner's. Errors have one shape (:mod:`service.errors`).

Solves run in solver processes, one pool per cost class (:mod:`service.pool`),
started by the lifespan in a thread, so the event loop answers ``/healthz`` at
once; until the pools are up ``/readyz`` and every solve answer 503
``not_ready``. The server process imports no solver package.

Infeasibility is answered with **200**: the request is well formed and the
answer is a result, as in the Python API and the CLI: ``status`` is
``infeasible`` and ``diagnosis`` names the (first) infeasible sample, the
binding contact and constraint and by how much it is violated. A 4xx would
make the HTTP entry point drift from the other two, and would throw away the
feasible samples of a plan.
"""

from __future__ import annotations

import asyncio
import threading
from contextlib import asynccontextmanager
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from fastapi import FastAPI
from starlette.middleware.gzip import GZipMiddleware

from service import docs, errors
from service.middleware import BodyLimit, RequestContext
from service.pool import Pool
from service.routes import allocations, backends, comparisons, health, plans, viewer
from service.settings import Settings, default_settings

DESCRIPTION = """\
Contact-location planning and critical-contact-force allocation for two-arm manipulation
with rolling contacts (Paljug, Yun, Kumar 1992), over HTTP.

SI units and radians everywhere (m, kg, s, N, N m, rad); each field's unit is in its
description. World frame x right, y up. Errors have one shape,
`{{"error": {{"code", "message", "field", "details"}}}}`; a physically infeasible request is
answered 200 with `status: "infeasible"` and a `diagnosis`.

Limits of this server (its settings): at most {max_samples} trajectory samples, {max_contacts}
contacts per allocation, {max_backends} backends per comparison, and an estimated work of
{max_cost:g} s per request (samples x the backend's per-sample cost); over them, 413 naming
the limit. Requests take at most {time_limit:g} s, queue included (504, and the work is
stopped). When the queue of a request's cost class is full: 503 with `Retry-After`.
"""


def _version() -> str:
    try:
        return version("rolling-contacts")
    except PackageNotFoundError:  # pragma: no cover - not installed
        return "0.0.0"


def make_pools(settings: Settings) -> dict[str, Pool]:
    """Build the small and the large pool (not started)."""
    return {
        "small": Pool("small", settings.small_workers, settings.small_queue, nice=0,
                      memory_bytes=settings.worker_memory_bytes,
                      part_bytes=settings.stream_part_bytes),
        "large": Pool("large", settings.large_workers, settings.large_queue, nice=10,
                      memory_bytes=settings.worker_memory_bytes,
                      part_bytes=settings.stream_part_bytes),
    }


def warm_up(app: FastAPI) -> None:
    """Start the solver pools (blocking); /readyz and the solves answer afterwards."""
    state = app.state
    with state.start_lock:
        if state.ready:
            return
        pools = make_pools(state.settings)
        found, _ = (pool.start() for pool in pools.values())
        state.pools, state.backends = pools, found
        state.backend_names = [b["name"] for b in found]
        state.ready = True


def shut_down(app: FastAPI) -> None:
    """Kill every solver process (blocking)."""
    app.state.ready = False
    for pool in (app.state.pools or {}).values():
        pool.stop()
    app.state.pools = None


def _log_failure(task: asyncio.Future) -> None:
    if not task.cancelled() and task.exception() is not None:
        errors.log.error("the solver processes did not start", exc_info=task.exception())


@asynccontextmanager
async def _lifespan(app: FastAPI):
    if app.state.ready or app.state.starting:  # started by its owner (warm_up): leave it
        yield
        return
    app.state.starting = True
    starting = asyncio.ensure_future(asyncio.to_thread(warm_up, app))
    starting.add_done_callback(_log_failure)
    try:
        yield
    finally:
        if not starting.done():
            await asyncio.wait({starting})
        await asyncio.to_thread(shut_down, app)
        app.state.starting = False


def _set(schema: dict[str, Any], path: list[str], **values: Any) -> None:
    """``schema[path...].update(values)`` if the path exists (list items by index)."""
    node: Any = schema
    for key in path:
        try:
            node = node[int(key)] if isinstance(node, list) else node[key]
        except (KeyError, IndexError, ValueError, TypeError):
            return
    node.update(values)


def apply_limits(spec: dict[str, Any], settings: Settings) -> dict[str, Any]:
    """Write the server's limits into the OpenAPI document where JSON Schema can say them."""
    s = spec["components"]["schemas"]
    n = settings.max_samples
    for col in ("t", "x", "y", "phi"):
        _set(s, ["SampledTrajectory", "properties", col], minItems=6, maxItems=n)
    _set(s, ["SinusoidTrajectory"], **{"x-max-samples": n})
    _set(s, ["SinusoidTrajectory", "properties", "duration"], description=(
        f"Duration of the plan [s]; duration x rate + 1 samples, at most {n} on this server "
        "(413 too_many_samples)."))
    for name in ("critical_force", "external_wrench"):
        for k, branch in enumerate(s.get("PlanRequest", {}).get("properties", {})
                                   .get(name, {}).get("anyOf", [])):
            if branch.get("type") == "array" and (name == "critical_force"
                                                  or branch["items"].get("type") == "array"):
                _set(s, ["PlanRequest", "properties", name, "anyOf", str(k)],
                     minItems=6, maxItems=n)
    for k in range(2):
        _set(s, ["AllocationRequest", "oneOf", str(k), "properties", "contacts"],
             maxItems=settings.max_contacts)
    backends = s.get("ComparisonRequest", {}).get("properties", {}).get("backends", {})
    for branch in backends.get("anyOf", []):
        if branch.get("type") == "array":
            branch["maxItems"] = settings.max_comparison_backends
    spec["info"]["x-limits"] = {
        "max_samples": n, "max_contacts": settings.max_contacts,
        "max_comparison_backends": settings.max_comparison_backends,
        "max_cost_us": settings.max_cost, "solver_time_limit_s": settings.solver_time_limit_s,
        "max_body_bytes": settings.max_body_bytes,
    }
    return spec


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the service with ``settings`` (default: from the environment)."""
    settings = settings or Settings()
    app = FastAPI(
        title="rolling-contacts",
        version=_version(),
        summary="Rolling-contact planning and force allocation (Paljug, Yun, Kumar 1992)",
        description=DESCRIPTION.format(
            max_samples=settings.max_samples, max_contacts=settings.max_contacts,
            max_backends=settings.max_comparison_backends, max_cost=settings.max_cost / 1e6,
            time_limit=settings.solver_time_limit_s),
        lifespan=_lifespan,
        docs_url=None,
        redoc_url=None,
    )
    state = app.state
    state.settings = settings
    state.ready = False
    state.starting = False
    state.pools = None
    state.backends = []
    state.backend_names = []
    state.start_lock = threading.Lock()
    errors.install(app)
    docs.install(app)
    app.add_middleware(BodyLimit, max_body_bytes=settings.max_body_bytes,
                       timeout_s=settings.body_timeout_s)
    app.add_middleware(RequestContext)
    # gzip when the client asks (Accept-Encoding); level 1: ~2.6x smaller plans at ~20 ms/MB,
    # where the default level 9 costs ten times that for 13 % more.
    app.add_middleware(GZipMiddleware, minimum_size=1024, compresslevel=1)
    for module in (plans, allocations, comparisons, backends, health, viewer):
        app.include_router(module.router)

    plain_openapi = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = apply_limits(plain_openapi(), settings)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
    return app


app = create_app()
__all__ = ["app", "create_app", "default_settings", "shut_down", "warm_up"]
