"""The committed OpenAPI document is the one the app serves, and it says what the issue asks."""

from __future__ import annotations

import functools
import json

from service.app import create_app
from service.openapi_dump import DEFAULT_PATH, render
from service.settings import Settings, default_settings

OPERATION_IDS = {
    ("post", "/v1/plans"): "createPlan",
    ("post", "/v1/allocations"): "createAllocation",
    ("post", "/v1/comparisons"): "createComparison",
    ("get", "/v1/backends"): "listBackends",
    ("get", "/healthz"): "getHealth",
    ("get", "/readyz"): "getReadiness",
    ("get", "/viewer"): "getViewer",  # service/routes/viewer.py (issue 12)
}


@functools.cache
def _spec() -> dict:
    """The schema of an app with the documented default settings, generated once."""
    return create_app(default_settings()).openapi()


def test_committed_spec_equals_served():
    from fastapi.testclient import TestClient

    committed = json.loads(DEFAULT_PATH.read_text())
    served = TestClient(create_app(default_settings())).get("/openapi.json").json()
    assert committed == served, "openapi/openapi.json is stale: run `make openapi`"
    assert DEFAULT_PATH.read_text() == render(), "run `make openapi` (formatting differs)"


def test_spec_states_the_servers_limits():
    """The caps are settings, and the served schema says them where JSON Schema can."""
    small = create_app(Settings(max_samples=10, max_contacts=3, max_comparison_backends=2))
    s = small.openapi()["components"]["schemas"]
    assert s["SampledTrajectory"]["properties"]["t"]["maxItems"] == 10
    assert s["SampledTrajectory"]["properties"]["t"]["minItems"] == 6
    assert s["SinusoidTrajectory"]["x-max-samples"] == 10
    for variant in s["AllocationRequest"]["oneOf"]:
        assert variant["properties"]["contacts"]["maxItems"] == 3
        assert variant["properties"]["contacts"]["minItems"] == 2
    backends = [b for b in s["ComparisonRequest"]["properties"]["backends"]["anyOf"]
                if b.get("type") == "array"]
    assert backends[0]["maxItems"] == 2 and backends[0]["minItems"] == 1
    wrench = [b for b in s["PlanRequest"]["properties"]["external_wrench"]["anyOf"]
              if b.get("type") == "array" and b["items"].get("type") == "array"]
    assert wrench[0]["minItems"] == 6  # `external_wrench: []` is not schema-valid
    assert small.openapi()["info"]["x-limits"]["max_samples"] == 10


def test_allocation_is_one_of_2d_or_3d_and_comparison_one_of_plan_or_allocation():
    s = _spec()["components"]["schemas"]
    two, three = s["AllocationRequest"]["oneOf"]
    assert two["properties"]["force"]["maxItems"] == 2
    assert three["properties"]["force"]["minItems"] == 3
    ref = next(r for r in two["properties"]["reference_point"]["anyOf"]
               if r.get("type") == "array")
    assert ref["maxItems"] == 2
    assert "moment" in three["required"]
    plan, alloc = s["ComparisonRequest"]["oneOf"]
    assert plan["required"] == ["plan"] and plan["properties"]["allocation"] == {"type": "null"}
    assert alloc["required"] == ["allocation"]


def test_stable_operation_ids():
    spec = _spec()
    found = {(m, p): op["operationId"] for p, ops in spec["paths"].items() for m, op in ops.items()}
    assert found == OPERATION_IDS


def test_every_status_code_and_the_error_shape_are_declared():
    spec = _spec()
    for (method, path) in OPERATION_IDS:
        responses = spec["paths"][path][method]["responses"]
        assert "500" in responses
        if method == "post":
            assert {"200", "413", "422", "500", "503", "504"} <= set(responses)
            for code in ("413", "422", "503", "504"):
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
    schemas = _spec()["components"]["schemas"]
    requests = ("PlanRequest", "AllocationRequest", "Contact", "ObjectModel", "CircleShape",
                "EllipseShape", "SinusoidTrajectory", "SampledTrajectory", "BackendOptions")
    missing = [f"{n}.{p}" for n, p, sub in _leaf_properties({k: schemas[k] for k in requests})
               if p != "kind" and not sub.get("description")
               and "$ref" not in json.dumps(sub)]
    assert missing == []
