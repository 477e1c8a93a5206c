"""Hand-written tests of each endpoint: physics through HTTP equals physics in process,
every bad input of issue 4 gets a 4xx with the field and a readable message."""

from __future__ import annotations

import asyncio
import json
import time

import httpx
import numpy as np
import pytest
from fastapi import Request
from tests_service_helpers import make_app

import planner
from planner.backends import available_backends
from planner.models import Plan
from service.app import create_app, shut_down
from service.routes.examples import ALLOCATION_EXAMPLES, HOLD, SHORT_PLAN
from service.solve import run_solve

pytestmark = pytest.mark.xdist_group("service-pools")  # one worker, one forkserver for the pools

COLUMNS = ("phi1", "phi2", "phi1_dot", "phi2_dot", "f1", "f2", "f_cc", "contact1", "contact2")


def _error(r, status, code, field=None):
    assert r.status_code == status, r.text
    err = r.json()["error"]
    assert set(err) == {"code", "message", "field", "details"}
    assert err["code"] == code, err
    if field is not None:
        assert err["field"] == field, err
        assert field in err["message"]
    return err


# ----------------------------------------------------------------------------- plans


def test_paper_plan_over_http_equals_in_process(paper_request):
    """Eqs. (31)-(34) through HTTP: same phi1, f1, ... as planner.plan to 1e-12."""
    from fastapi.testclient import TestClient

    app = make_app(max_samples=8001)
    try:
        with TestClient(app) as c:
            r = c.post("/v1/plans", json=paper_request)
    finally:
        shut_down(app)
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    got = Plan.model_validate_json(r.content)
    ref = planner.plan(paper_request)
    assert len(got.t) == 8001 and got.status.value == "optimal"
    for name in COLUMNS:
        np.testing.assert_allclose(got.array(name), ref.array(name), rtol=0, atol=1e-12)
    # the physics, not only "it runs": f_cc = f_cc^d (Eq. 37) and force balance (Eq. 29)
    np.testing.assert_allclose(got.array("f_cc"), 10.0, atol=1e-6)
    np.testing.assert_allclose(got.array("f1") + got.array("f2"), got.array("resultant_force"),
                               atol=1e-9)
    assert r.content == got.model_dump_json().encode()  # dump_plan_json == model_dump_json


def test_infeasible_plan_is_200_with_diagnosis(client):
    req = {**SHORT_PLAN, "friction_coefficient": 0.05, "external_wrench": [0.0, 0.0, 1.0]}
    r = client.post("/v1/plans", json=req)
    assert r.status_code == 200
    body = r.json()
    assert body["status"] == "infeasible"
    assert set(body["sample_status"]) == {"infeasible"}
    d = body["diagnosis"]
    assert d["sample"] == 0 and d["contact"] in (0, 1) and d["violation"] > 0
    assert "(16)" in d["constraint"]


def _samples(n=8, **over):
    t = list(np.linspace(0.0, 0.7, n))
    return {"trajectory": {"kind": "samples", "t": t, "x": [0.0] * n, "y": [0.3] * n,
                           "phi": [0.0] * n, **over}}


BAD_PLANS = [
    ("NaN", b'{"friction_coefficient": NaN}', "friction_coefficient", "finite"),
    ("Infinity", b'{"critical_force": Infinity}', "critical_force", "finite"),
    ("-Infinity", b'{"gravity": [0, -Infinity]}', "gravity.1", "finite"),
    ("1e999", b'{"object": {"mass": 1e999}}', "object.mass", "finite"),
    ("zero mass", {"object": {"mass": 0}}, "object.mass", "greater than 0"),
    ("negative mass", {"object": {"mass": -0.43}}, "object.mass", "greater than 0"),
    ("zero radius", {"object": {"shape": {"kind": "circle", "radius": 0}}},
     "object.shape.circle.radius", "greater than or equal to 0.000001"),
    ("negative radius", {"object": {"shape": {"kind": "circle", "radius": -0.1}}},
     "object.shape.circle.radius", "greater than or equal to 0.000001"),
    ("zero inertia", {"object": {"inertia": 0}}, "object.inertia", "greater than 0"),
    ("zero friction", {"friction_coefficient": 0}, "friction_coefficient", "greater than 0"),
    ("negative friction", {"friction_coefficient": -0.5}, "friction_coefficient",
     "greater than 0"),
    ("t not increasing", _samples(t=[0, 0.1, 0.2, 0.2, 0.3, 0.4, 0.5, 0.6]),
     "trajectory.samples.t", "strictly increasing"),
    ("t mismatched", _samples(x=[0.0] * 7), "trajectory.samples.x", "t has 8"),
    ("per-sample force mismatched", {**_samples(), "critical_force": [10.0] * 5},
     "critical_force", "the trajectory has 8"),
    ("empty wrench list", {"external_wrench": []}, "external_wrench", "an empty list"),
    ("overflowing sample count",
     {"trajectory": {"kind": "sinusoid", "duration": 1e200, "rate": 1e200}},
     "trajectory.sinusoid.duration", "less than or equal to 1000000"),
    ("wrong type", {"backend_options": {"warm_start": 0}}, "backend_options.warm_start",
     "boolean"),
    ("string number", {"object": {"mass": "0.43"}}, "object.mass", "number"),
    ("unknown field", {"masss": 1}, "masss", "not a known field"),
]


@pytest.mark.parametrize("body, field, words", [b[1:] for b in BAD_PLANS],
                         ids=[b[0] for b in BAD_PLANS])
def test_bad_plan_input_is_422_naming_the_field(client, body, field, words):
    if isinstance(body, bytes):
        r = client.post("/v1/plans", content=body, headers={"content-type": "application/json"})
    else:
        r = client.post("/v1/plans", json=body)
    err = _error(r, 422, "invalid_input", field)
    assert words in err["message"], err["message"]


def test_unknown_backend_names_the_installed_ones(client):
    err = _error(client.post("/v1/plans", json={**SHORT_PLAN, "backend": "gurobi"}), 422, "unknown_backend",
                 "backend")
    assert "gurobi" in err["message"]
    for name in available_backends():
        assert name in err["message"]


def test_malformed_json_is_422(client):
    for body in (b'{"friction_', b"\xff\xfe{}", b""):
        r = client.post("/v1/plans", content=body, headers={"content-type": "application/json"})
        assert r.status_code == 422, r.text
        assert r.json()["error"]["code"] in ("malformed_json", "invalid_input")


def test_too_many_samples_is_413(client):
    req = {**SHORT_PLAN, "trajectory": {**SHORT_PLAN["trajectory"], "duration": 8.0,
                                        "rate": 1000.0}}
    err = _error(client.post("/v1/plans", json=req), 413, "too_many_samples", "trajectory")
    assert "8001" in err["message"] and "1001" in err["message"]


def test_body_over_limit_is_413(client):
    n = 60_000  # about 1.6 MB of samples, over the 1 MB test limit
    big = _samples(n)
    r = client.post("/v1/plans", json=big)
    _error(r, 413, "body_too_large")
    # also when streamed without a Content-Length
    raw = json.dumps(big).encode()
    chunks = (raw[i:i + 65536] for i in range(0, len(raw), 65536))
    r = client.post("/v1/plans", content=chunks, headers={"content-type": "application/json"})
    _error(r, 413, "body_too_large")


def test_unknown_path_and_method(client):
    _error(client.get("/v2/plans"), 404, "not_found")
    r = client.get("/v1/plans")
    _error(r, 405, "method_not_allowed")
    assert "POST" in r.headers["allow"]


# ----------------------------------------------------------------------------- allocations


def test_allocation_eq19_critical_force_and_balance(client):
    r = client.post("/v1/allocations", json=HOLD)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["status"] == "optimal"
    f = np.array(body["forces"])
    np.testing.assert_allclose(f.sum(axis=0), HOLD["force"], atol=1e-9)  # Eq. (29)
    assert body["critical_force"] == pytest.approx(10.0, abs=1e-9)  # Eq. (19)
    assert body == json.loads(planner.allocate(HOLD).model_dump_json()) | {
        "solver": body["solver"]}


def test_infeasible_allocation_is_200_with_binding_contact(client):
    r = client.post("/v1/allocations", json=ALLOCATION_EXAMPLES["infeasible"]["value"])
    assert r.status_code == 200
    body = r.json()
    assert body["status"] == "infeasible"
    assert body["diagnosis"]["contact"] == 0 and "(16)" in body["diagnosis"]["constraint"]
    assert body["diagnosis"]["violation"] > 0


def test_bad_allocation_input(client):
    bad = {**HOLD, "contacts": [{**HOLD["contacts"][0], "friction_coefficient": 0},
                                HOLD["contacts"][1]]}
    _error(client.post("/v1/allocations", json=bad), 422, "invalid_input",
           "contacts.0.friction_coefficient")
    _error(client.post("/v1/allocations", json={**HOLD, "contacts": HOLD["contacts"][:1]}), 422,
           "invalid_input", "contacts")
    _error(client.post("/v1/allocations", json={**HOLD, "force": [0.0, 1.0, 2.0, 3.0]}), 422,
           "invalid_input", "force")
    _error(client.post("/v1/allocations", json={**HOLD, "backend": "nope"}), 422,
           "unknown_backend", "backend")


# ----------------------------------------------------------------------------- comparisons


def test_comparison_backends_agree(client):
    names = ["closed-form", "cvxpy:CLARABEL", "batched:osqp"]
    r = client.post("/v1/comparisons", json={"plan": SHORT_PLAN, "backends": names})
    assert r.status_code == 200, r.text
    rows = r.json()["backends"]
    assert [b["name"] for b in rows] == names
    for b in rows:
        assert b["status"] in ("optimal", "inaccurate") and b["error"] is None
        assert b["max_force_deviation_n"] < 1e-4
    r = client.post("/v1/comparisons", json={"allocation": HOLD, "backends": names})
    assert r.status_code == 200 and len(r.json()["backends"]) == 3


def test_comparison_second_call_still_works(client):
    """Repeated comparisons work (planner.compare was once shadowed by its own submodule)."""
    for _ in range(2):
        r = client.post("/v1/comparisons", json={"allocation": HOLD, "backends": ["closed-form"]})
        assert r.status_code == 200


def test_bad_comparison_input(client):
    _error(client.post("/v1/comparisons", json={"allocation": HOLD,
                                                 "backends": ["closed-form", "zzz"]}),
           422, "unknown_backend", "backends.1")
    _error(client.post("/v1/comparisons", json={"allocation": HOLD, "reference": "zzz"}),
           422, "unknown_backend", "reference")
    _error(client.post("/v1/comparisons", json={"allocation": HOLD, "plan": SHORT_PLAN}),
           422, "invalid_input", "plan")
    long = {**SHORT_PLAN, "trajectory": {**SHORT_PLAN["trajectory"], "rate": 10_000.0}}
    _error(client.post("/v1/comparisons", json={"plan": long}), 413, "too_many_samples",
           "plan.trajectory")


# ----------------------------------------------------------------------------- backends, health


def test_backends_lists_installed_with_capabilities(client):
    r = client.get("/v1/backends")
    assert r.status_code == 200
    rows = r.json()
    assert [b["name"] for b in rows] == available_backends()
    assert rows[0]["name"] == "closed-form"
    clarabel = next(b for b in rows if b["name"] == "cvxpy:CLARABEL")
    assert clarabel["socp"] and clarabel["qp"]


def test_health_and_readiness():
    from fastapi.testclient import TestClient

    app = create_app()  # not started: /readyz and every solve say 503 until the pools are up
    c = TestClient(app, raise_server_exceptions=False)  # no lifespan: no start-up
    assert c.get("/healthz").json() == {"status": "ok"}
    for r in (c.get("/readyz"), c.post("/v1/allocations", json=HOLD), c.get("/v1/backends")):
        assert r.status_code == 503 and r.json()["error"]["code"] == "not_ready"
        assert r.headers["retry-after"] == "1"
    with TestClient(app) as c:  # the lifespan starts the pools in a thread
        for _ in range(1200):  # bounded wait, not a timing assertion
            r = c.get("/readyz")
            if r.status_code == 200:
                break
            time.sleep(0.05)
        assert r.status_code == 200 and r.json()["backends"] == len(available_backends())
        assert c.post("/v1/allocations", json=HOLD).status_code == 200
    assert app.state.pools is None  # the lifespan's end killed the solver processes


# ----------------------------------------------------------------------------- time limit, loop


def _slow_request(rate=200.0):
    """A plan on a per-sample conic backend: seconds of solves (0.5 s at `rate` Hz)."""
    return {**SHORT_PLAN, "trajectory": {**SHORT_PLAN["trajectory"], "rate": rate},
            "backend": "cvxpy:OSQP"}


def test_solver_time_limit_gives_504_and_kills_the_work():
    """At the limit the solver process is killed and replaced before the slot is free again."""
    import psutil
    from fastapi.testclient import TestClient

    app = make_app(solver_time_limit_s=0.3, small_cost=1.0)  # every solve is "large"
    try:
        pool = app.state.pools["large"]
        [before] = pool.pids()
        with TestClient(app, raise_server_exceptions=False) as c:
            r = c.post("/v1/plans", json=_slow_request(rate=1000.0))
            err = _error(r, 504, "solver_time_limit")
            assert "0.3 s" in err["message"] and "stopped" in err["message"]
            assert not psutil.pid_exists(before) or psutil.Process(before).status() == "zombie"
            # the next solve waits for the replacement, then runs on it
            app.state.settings.solver_time_limit_s = 60.0
            r = c.post("/v1/allocations", json={**HOLD, "backend": "cvxpy:CLARABEL"})
            assert r.status_code == 200, r.text
        [after] = pool.pids()
        assert after != before and pool.stats() == {"workers": 1, "busy": 0, "queued": 0}
    finally:
        shut_down(app)


def test_solves_do_not_block_the_event_loop():
    """While a solve runs in its process, /healthz and /readyz answer (and show it busy)."""
    app = make_app(small_cost=1.0)

    async def main():
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://t") as c:
            slow = asyncio.create_task(c.post("/v1/plans", json=_slow_request(), timeout=120))
            for _ in range(2400):  # until the solve has its worker (bounded wait)
                pools = (await c.get("/readyz")).json()["pools"]
                if pools["large"]["busy"] == 1:
                    break
                await asyncio.sleep(0.01)
            assert pools["large"]["busy"] == 1
            assert (await c.get("/healthz")).status_code == 200
            return await slow

    try:
        r = asyncio.run(main())
    finally:
        shut_down(app)
    assert r.status_code == 200


# ----------------------------------------------------------------------------- CLI


def test_serve_subcommand_is_registered():
    from planner.cli import build_parser

    args = build_parser().parse_args(["serve", "--host", "0.0.0.0", "--port", "9001",
                                      "--workers", "2"])
    assert (args.host, args.port, args.workers) == ("0.0.0.0", 9001, 2)
    assert args.func.__module__ == "service.cli"


# ----------------------------------------------------------------------------- admission, errors


def test_admission_caps_are_413_naming_the_limit_and_setting():
    from fastapi.testclient import TestClient

    app = make_app(max_contacts=3, max_comparison_backends=2, max_cost=1e6)
    try:
        with TestClient(app, raise_server_exceptions=False) as c:
            many = {**HOLD, "critical_force": None,
                    "contacts": HOLD["contacts"] * 2}  # 4 contacts, over 3
            err = _error(c.post("/v1/allocations", json=many), 413, "too_many_contacts",
                         "contacts")
            assert "limit of 3" in err["message"] and "ROLLING_CONTACTS_MAX_CONTACTS" in (
                err["message"])
            err = _error(c.post("/v1/comparisons", json={
                "allocation": HOLD, "backends": ["closed-form", "cvxpy:ECOS", "batched:osqp"]}),
                413, "too_many_backends", "backends")
            assert "limit of 2" in err["message"]
            # the default (every installed backend) is over the limit too, and says so
            err = _error(c.post("/v1/comparisons", json={"allocation": HOLD}), 413,
                         "too_many_backends", "backends")
            assert "default" in err["message"]
            # 101 samples x cvxpy (3000 us each) = 0.3 s: fine; x 10 = 3 s: over 1 s
            ok = _slow_request(rate=200.0)
            assert c.post("/v1/plans", json=ok).status_code == 200
            costly = {**ok, "trajectory": {**ok["trajectory"], "rate": 1000.0}}
            err = _error(c.post("/v1/plans", json=costly), 413, "too_costly", "trajectory")
            assert "ROLLING_CONTACTS_MAX_COST" in err["message"] and "1 s" in err["message"]
    finally:
        shut_down(app)


def test_only_planner_errors_are_4xx_anything_else_is_a_logged_500(caplog):
    """A non-PlannerError in a solver process (here: a job it does not know, a KeyError) and
    an exception escaping a route are 500 internal_error with Connection: close, logged."""
    from fastapi.testclient import TestClient

    app = make_app()

    @app.post("/test/bad-job")
    async def bad_job(request: Request):
        return await run_solve(request, "small", "no-such-job", None)

    @app.get("/test/crash")
    async def crash():
        raise RuntimeError("a bug")

    try:
        with TestClient(app, raise_server_exceptions=False) as c:
            r = c.post("/test/bad-job")
            err = _error(r, 500, "internal_error")
            assert "KeyError" in err["message"] and r.headers["connection"] == "close"
            assert "solver traceback" in caplog.text and "KeyError" in caplog.text
            r = c.get("/test/crash")
            _error(r, 500, "internal_error")
            assert r.headers["connection"] == "close" and "x-request-id" in r.headers
            # the solver process survived its job's exception and still answers
            assert c.post("/v1/allocations", json=HOLD).status_code == 200
    finally:
        shut_down(app)


def test_echoed_input_is_truncated(client):
    r = client.post("/v1/plans", json={**SHORT_PLAN, "backend": "b" * 500_000})
    err = _error(r, 422, "unknown_backend", "backend")
    assert len(r.content) < 3000 and "(500000 characters)" in err["message"]
    r = client.post("/v1/plans", json={**SHORT_PLAN, "k" * 100_000: 1})
    assert r.status_code == 422 and len(r.content) < 3000
