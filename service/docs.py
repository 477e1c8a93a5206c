"""API documentation that works offline: Swagger UI at /docs and ReDoc at /redoc.

The assets (``swagger-ui-bundle.js``, ``swagger-ui.css``, ``redoc.standalone.js``)
come from the ``fastapi-offline`` package and are served by the app itself
under ``/docs/assets``; the pages start them from small script files of this
package (no inline script, so the pages run under a strict
``Content-Security-Policy``, :data:`service.middleware.DOCS_CSP`).
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from fastapi import FastAPI, HTTPException
from fastapi.responses import FileResponse, HTMLResponse

VENDOR = Path(str(files("fastapi_offline") / "static"))
OWN = Path(__file__).resolve().parent / "static"
ASSETS = {
    "swagger-ui-bundle.js": VENDOR / "swagger-ui-bundle.js",
    "swagger-ui.css": VENDOR / "swagger-ui.css",
    "redoc.standalone.js": VENDOR / "redoc.standalone.js",
    "favicon.png": VENDOR / "favicon.png",
    "swagger-init.js": OWN / "swagger-init.js",
    "redoc-init.js": OWN / "redoc-init.js",
}
MEDIA = {".js": "text/javascript", ".css": "text/css", ".png": "image/png"}

_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>{title}</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="/docs/assets/favicon.png">{css}
</head><body>
<div id="{dom}"></div>
<script src="/docs/assets/{bundle}"></script>
<script src="/docs/assets/{init}"></script>
</body></html>
"""


def install(app: FastAPI) -> None:
    """Add /docs, /redoc and /docs/assets/{name} (not in the OpenAPI document)."""
    title = app.title

    @app.get("/docs", include_in_schema=False)
    async def swagger_ui() -> HTMLResponse:
        return HTMLResponse(_PAGE.format(
            title=f"{title}: Swagger UI", dom="swagger-ui", bundle="swagger-ui-bundle.js",
            init="swagger-init.js",
            css='\n<link rel="stylesheet" href="/docs/assets/swagger-ui.css">'))

    @app.get("/redoc", include_in_schema=False)
    async def redoc() -> HTMLResponse:
        return HTMLResponse(_PAGE.format(title=f"{title}: ReDoc", dom="redoc",
                                         bundle="redoc.standalone.js", init="redoc-init.js",
                                         css=""))

    @app.get("/docs/assets/{name}", include_in_schema=False)
    async def asset(name: str) -> FileResponse:
        path = ASSETS.get(name)
        if path is None:
            raise HTTPException(404)
        return FileResponse(path, media_type=MEDIA[path.suffix])
