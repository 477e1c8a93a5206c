"""End to end: the real ``rolling-contacts serve`` (uvicorn) on a free loopback port.

The paper plan over HTTP has the same physics as in process (phi1, f1, ... to
1e-12), bad inputs get 4xx with a readable message, and a short closed-loop
simulation driven over HTTP (``rolling-contacts simulate --service URL``)
matches the in-process one.
"""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner.cli import main
from planner.models import Plan
from tests.live_server import http_post

pytestmark = pytest.mark.xdist_group("live-server")  # one server (tests/conftest.py)

COLUMNS = ("phi1", "phi2", "phi1_dot", "phi2_dot", "phi1_ddot", "phi2_ddot", "f1", "f2", "f_cc",
           "contact1", "contact2", "friction_angle1", "friction_angle2")


@pytest.fixture(scope="module")
def server(live_server):
    """The shared default server (its solver time limit is the default 60 s)."""
    return live_server


def test_paper_plan_same_physics_as_in_process(server, paper_request):
    r = http_post(f"{server}/v1/plans", json=paper_request, timeout=60)
    assert r.status_code == 200, r.text[:500]
    got = Plan.model_validate_json(r.content)
    ref = planner.plan(paper_request)
    assert len(got.t) == len(ref.t) == 8001
    for name in COLUMNS:
        np.testing.assert_allclose(got.array(name), ref.array(name), rtol=0, atol=1e-12,
                                   err_msg=name)
    assert list(got.sample_status) == list(ref.sample_status)


@pytest.mark.parametrize("body, status, code", [
    (b'{"friction_coefficient": NaN}', 422, "invalid_input"),
    (b'{"object": {"mass": 0}}', 422, "invalid_input"),
    (b'{"object": {"shape": {"kind": "circle", "radius": -1}}}', 422, "invalid_input"),
    (b'{"object": {"inertia": -1}}', 422, "invalid_input"),
    (b'{"friction_coefficient": 0}', 422, "invalid_input"),
    ((b'{"trajectory": {"kind": "samples", "t": [0, 1, 1, 2, 3, 4], "x": [0, 0, 0, 0, 0, 0], '
     b'"y": [0, 0, 0, 0, 0, 0], "phi": [0, 0, 0, 0, 0, 0]}}'), 422, "invalid_input"),
    (b'{"backend": "cplex"}', 422, "unknown_backend"),
    (b'{"trajectory": {"kind": "sinusoid", "duration": 1000, "rate": 1000}}', 413,
     "too_many_samples"),
    (b'{"friction', 422, "malformed_json"),
])
def test_bad_inputs_get_4xx_with_a_message(server, body, status, code):
    r = http_post(f"{server}/v1/plans", content=body,
                   headers={"content-type": "application/json"}, timeout=30)
    assert r.status_code == status, r.text
    err = r.json()["error"]
    assert err["code"] == code and len(err["message"]) > 10


def test_body_too_large_on_the_wire(server):
    body = b'{"backend": "' + b"x" * (9 * 1024 * 1024) + b'"}'
    r = http_post(f"{server}/v1/plans", content=body,
                   headers={"content-type": "application/json"}, timeout=30)
    assert r.status_code == 413 and r.json()["error"]["code"] == "body_too_large"


def test_simulation_driven_over_http_matches_in_process(server, tmp_path, capsys):
    """``rolling-contacts simulate --service URL`` completes, and matches the in-process run.

    The command runs in this process (its console script is tested in
    tests/planner/test_cli_and_models.py); the server is the real one.
    """
    out = tmp_path / "http"
    code = main(["simulate", "--service", server, "--duration", "0.2", "--no-animate",
                 "--no-figures", "--no-progress", "-o", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.out + captured.err
    assert "scenario paper" in captured.out
    assert (out / "metrics.json").is_file() and not list(out.glob("*.png"))
    assert "(figures: none)" in captured.out

    from dataclasses import replace

    from controller.plan_source import HttpPlanSource, InProcessPlanSource
    from controller.simulate import preset, run

    sc = replace(preset("paper"), duration=0.2)
    with HttpPlanSource(server) as source:
        over_http = run(sc, source, progress=False)
    in_process = run(sc, InProcessPlanSource(), progress=False)
    for key, value in in_process.traj.items():
        np.testing.assert_allclose(over_http.traj[key], value, rtol=0, atol=1e-9, err_msg=key)
