"""Binary plans over HTTP: content negotiation (Accept) and gzip (Accept-Encoding), issue 13."""

from __future__ import annotations

import gzip

import numpy as np
import pytest

import planner
from planner.encoding import (
    ARROW_MEDIA_TYPE,
    NPZ_MEDIA_TYPE,
    decode_arrow_columns,
    decode_npz_columns,
    decode_plan,
)
from planner.models import Plan
from service.routes.plans import negotiate

pytestmark = pytest.mark.xdist_group("service-pools")  # one worker, one forkserver for the pools

SHORT = {"trajectory": {"kind": "sinusoid", "duration": 0.5, "rate": 200.0}}


@pytest.fixture(scope="module")
def reference() -> Plan:
    return planner.plan(SHORT)


@pytest.mark.parametrize(("media_type", "fmt"), [(NPZ_MEDIA_TYPE, "npz"),
                                                 (ARROW_MEDIA_TYPE, "arrow")])
def test_binary_plan_has_the_json_plans_columns(client, reference, media_type, fmt):
    r = client.post("/v1/plans", json=SHORT, headers={"Accept": media_type})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == media_type
    got = decode_plan(r.content, fmt)
    as_json = Plan.model_validate_json(client.post("/v1/plans", json=SHORT).content)
    for name in Plan.model_fields:
        a, b = getattr(got, name), getattr(as_json, name)
        if isinstance(a, np.ndarray):
            assert a.dtype.kind == b.dtype.kind and a.shape == b.shape, name
            assert np.array_equal(a, b), name  # bit for bit: same solve, same numbers
    np.testing.assert_allclose(got.array("f1"), reference.array("f1"), rtol=0, atol=1e-12)
    decode = decode_npz_columns if fmt == "npz" else decode_arrow_columns
    columns, meta = decode(r.content)
    assert meta["status"] == reference.status.value and columns["theta1"].shape[1] == 3


def test_gzip_on_request_only(client):
    r = client.post("/v1/plans", json=SHORT, headers={"Accept": NPZ_MEDIA_TYPE,
                                                      "Accept-Encoding": "gzip"})
    assert r.headers.get("content-encoding") == "gzip"
    plain = client.post("/v1/plans", json=SHORT, headers={"Accept": NPZ_MEDIA_TYPE,
                                                          "Accept-Encoding": "identity"})
    assert "content-encoding" not in plain.headers
    # httpx decodes gzip transparently: both carry the same archive
    assert decode_npz_columns(r.content)[0].keys() == decode_npz_columns(plain.content)[0].keys()
    assert len(gzip.compress(plain.content, 1)) < len(plain.content)


def test_unacceptable_format_is_406_naming_the_formats(client):
    r = client.post("/v1/plans", json=SHORT, headers={"Accept": "text/csv"})
    assert r.status_code == 406
    err = r.json()["error"]
    assert err["code"] == "not_acceptable" and err["field"] == "Accept"
    assert NPZ_MEDIA_TYPE in err["message"] and ARROW_MEDIA_TYPE in err["message"]


@pytest.mark.parametrize(("accept", "chosen"), [
    (None, "application/json"),
    ("", "application/json"),
    ("*/*", "application/json"),
    ("application/*;q=0.5, application/x-npz", NPZ_MEDIA_TYPE),
    ("application/x-npz;q=0.2, application/vnd.apache.arrow.stream;q=0.9", ARROW_MEDIA_TYPE),
    ("text/html, application/vnd.apache.arrow.stream", ARROW_MEDIA_TYPE),
    ("application/json, application/x-npz", "application/json"),  # ties: the client's order
    ("application/x-npz;q=bad, application/json;q=0.1", "application/json"),
])
def test_negotiation_follows_the_weights(accept, chosen):
    assert negotiate(accept) == chosen


def test_openapi_documents_the_media_types(client):
    spec = client.get("/openapi.json").json()
    content = spec["paths"]["/v1/plans"]["post"]["responses"]["200"]["content"]
    assert {"application/json", NPZ_MEDIA_TYPE, ARROW_MEDIA_TYPE} <= set(content)
    assert "406" in spec["paths"]["/v1/plans"]["post"]["responses"]
