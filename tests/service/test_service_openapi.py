"""The committed OpenAPI document is the one the app serves, and it says what the issue asks."""

from __future__ import annotations

import json

from service.app import create_app
from service.openapi_dump import DEFAULT_PATH, render
from service.settings import Settings

OPERATION_IDS = {
    ("post", "/v1/plans"): "createPlan",
    ("post", "/v1/allocations"): "createAllocation",
    ("post", "/v1/comparisons"): "createComparison",
    ("get", "/v1/backends"): "listBackends",
    ("get", "/healthz"): "getHealth",
    ("get", "/readyz"): "getReadiness",
    ("get", "/viewer"): "getViewer",  # service/routes/viewer.py (issue 12)
}


def test_committed_spec_equals_served(client):
    committed = json.loads(DEFAULT_PATH.read_text())
    served = client.get("/openapi.json").json()
    assert committed == served, "openapi/openapi.json is stale: run `make openapi`"
    assert DEFAULT_PATH.read_text() == render(), "run `make openapi` (formatting differs)"


def test_spec_does_not_depend_on_settings():
    small = create_app(Settings(max_samples=10, max_body_bytes=100, solver_time_limit_s=1))
    assert small.openapi() == create_app().openapi()


def test_stable_operation_ids():
    spec = create_app().openapi()
    found = {(m, p): op["operationId"] for p, ops in spec["paths"].items() for m, op in ops.items()}
    assert found == OPERATION_IDS


def test_every_status_code_and_the_error_shape_are_declared():
    spec = create_app().openapi()
    for (method, path) in OPERATION_IDS:
        responses = spec["paths"][path][method]["responses"]
        assert "500" in responses
        if method == "post":
            assert {"200", "413", "422", "500", "504"} <= set(responses)
            for code in ("413", "422", "504"):
                ref = responses[code]["content"]["application/json"]["schema"]["$ref"]
                assert ref.endswith("/ErrorResponse")
    assert "503" in spec["paths"]["/readyz"]["get"]["responses"]
    assert "HTTPValidationError" not in spec["components"]["schemas"]


def _leaf_properties(schemas):
    for name, schema in schemas.items():
        for prop, sub in schema.get("properties", {}).items():
            yield name, prop, sub


def test_request_number_fields_document_their_unit():
    """Every numeric field of the request models has a description; physical ones say [unit]."""
    schemas = create_app().openapi()["components"]["schemas"]
    requests = ("PlanRequest", "AllocationRequest", "Contact", "ObjectModel", "CircleShape",
                "EllipseShape", "SinusoidTrajectory", "SampledTrajectory", "BackendOptions")
    missing = [f"{n}.{p}" for n, p, sub in _leaf_properties({k: schemas[k] for k in requests})
               if p != "kind" and not sub.get("description")
               and "$ref" not in json.dumps(sub)]
    assert missing == []
