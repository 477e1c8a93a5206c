"""An ellipse scenario planned by the real service (uvicorn over loopback) and simulated.

``rolling-contacts simulate --scenario FILE --service URL`` runs an ellipse
(semi-axes 0.13 m, 0.09 m) end to end, and the plan over HTTP drives the same
closed loop as the in-process planner (every logged column to 1e-9).
"""

from __future__ import annotations

import copy
import json

import numpy as np
import psutil
import pytest

from controller.plan_source import HttpPlanSource, InProcessPlanSource
from controller.simulate import PAPER_REQUEST, from_dict, run
from planner.cli import main


def _scenario() -> dict:
    req = copy.deepcopy(PAPER_REQUEST)
    req["object"]["shape"] = {"kind": "ellipse", "semi_axes": [0.13, 0.09]}
    req["trajectory"]["duration"] = 0.3
    return {"base": "paper", "request": req, "duration": 0.2}


pytestmark = pytest.mark.xdist_group("live-server")  # one server (tests/conftest.py)


@pytest.fixture(scope="module")
def server(live_server):
    return live_server


def test_ellipse_simulated_over_http_matches_in_process(server, tmp_path, capsys):
    f = tmp_path / "ellipse.json"
    f.write_text(json.dumps(_scenario()))
    out = tmp_path / "out"
    code = main(["simulate", "--scenario", str(f), "--service", server, "--no-progress",
                 "--no-figures", "-o", str(out)])  # in this process; the server is the real one
    captured = capsys.readouterr()
    assert code == 0, captured.out + captured.err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["slip_events"] == 0 and metrics["separation_events"] == 0
    assert metrics["max_constraint_drift_m"] < 1e-9

    sc = from_dict(_scenario())
    with HttpPlanSource(server) as source:
        over_http = run(sc, source, progress=False)
    in_process = run(sc, InProcessPlanSource(), progress=False)
    assert over_http.plant.system.ball.shape is not None
    for key, value in in_process.traj.items():
        np.testing.assert_allclose(over_http.traj[key], value, rtol=0, atol=1e-9, err_msg=key)


def _connections_to(url: str) -> list:
    port = int(url.rsplit(":", 1)[1])
    return {c.laddr for c in psutil.Process().net_connections(kind="tcp")
            if c.raddr and c.raddr.port == port and c.status == psutil.CONN_ESTABLISHED}


def test_http_plan_source_reuses_one_connection_and_closes_it(server):
    """Consecutive plans from one source go over one keep-alive connection; close() ends it."""
    req = _scenario()["request"]
    before = _connections_to(server)  # other tests' clients may hold some
    with HttpPlanSource(server) as source:
        plans = [source.get_plan(req), source.get_plan(req)]
        [mine] = _connections_to(server) - before
    assert mine not in _connections_to(server)
    np.testing.assert_array_equal(plans[0].array("phi1"), plans[1].array("phi1"))


def test_http_plan_source_formats_carry_the_same_plan(server):
    """npz (the default), Arrow and JSON over the real server: the same columns, bit for bit."""
    from controller.plan_source import plan_arrays

    req = _scenario()["request"]
    got = {}
    for fmt in ("npz", "arrow", "json"):
        with HttpPlanSource(server, fmt=fmt) as source:
            got[fmt] = plan_arrays(source.get_plan(req))
    for fmt in ("arrow", "json"):
        assert got[fmt].keys() == got["npz"].keys()
        for k, v in got["npz"].items():
            np.testing.assert_array_equal(got[fmt][k], v, err_msg=f"{fmt} {k}")
