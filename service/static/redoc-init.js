// ReDoc for the service's own OpenAPI document; no third-party origin is contacted.
Redoc.init("/openapi.json", { hideDownloadButton: false }, document.getElementById("redoc"));
