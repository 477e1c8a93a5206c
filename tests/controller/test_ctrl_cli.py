"""The simulate subcommand through a tiny argparse harness, and the plan sources."""

from __future__ import annotations

import argparse
import json

import httpx
import numpy as np
import pytest

import controller.plan_source as ps
import planner
from controller.cli import register


def _parser():
    parser = argparse.ArgumentParser(prog="rolling-contacts")
    register(parser.add_subparsers(dest="command", required=True))
    return parser


def test_register_adds_simulate_with_its_options():
    args = _parser().parse_args(["simulate", "--scenario", "experiment", "--no-feedforward",
                                 "--duration", "0.5", "--seed", "3", "-o", "out"])
    assert args.command == "simulate" and args.scenario == "experiment"
    assert args.feedforward_phi is False and args.duration == 0.5 and args.seed == 3
    assert _parser().parse_args(["simulate", "-o", "x", "--feedforward"]).feedforward_phi is True


def test_simulate_writes_metrics_trajectory_and_figures(tmp_path):
    # --no-animate: no test here reads the paper scenario's default MP4 (test_animate's do)
    args = _parser().parse_args(["simulate", "--duration", "0.2", "--no-progress",
                                 "--no-animate", "-o", str(tmp_path)])
    assert args.func(args) == 0
    def no_nan(name):
        raise AssertionError(f"metrics.json holds {name}: not strict JSON")

    m = json.loads((tmp_path / "metrics.json").read_text(), parse_constant=no_nan)
    for key in ("max_abs_error_x_m", "max_abs_error_y_m", "max_abs_error_after_1s_x_m",
                "max_abs_error_after_1s_y_m", "settle_time_s", "f_cc_time_constant_s",
                "max_friction_angle_after_1s_rad", "max_phi_error_after_1s_rad",
                "min_normal_force_n", "slip_events", "separation_events",
                "max_constraint_drift_m", "wall_time_s", "simulated_time_s"):
        assert key in m
    assert (tmp_path / "trajectory.csv").exists() and (tmp_path / "trajectory.npz").exists()
    for name in ("figure7_position.png", "figure8_palms.png", "figure9_forces.png"):
        assert (tmp_path / name).stat().st_size > 1000


def test_http_plan_source_posts_the_request_and_reports_an_http_error():
    seen = {}

    def handler(request: httpx.Request) -> httpx.Response:
        seen["url"] = str(request.url)
        seen["body"] = json.loads(request.content)
        return httpx.Response(422, json={"detail": "nope"})

    client = httpx.Client(transport=httpx.MockTransport(handler))
    src = ps.HttpPlanSource("http://svc:8000/", client=client)
    with pytest.raises(ps.PlanSourceError, match="HTTP 422"):
        src.get_plan({"critical_force": 10.0})
    assert seen["url"] == "http://svc:8000/v1/plans"
    assert seen["body"] == {"critical_force": 10.0}


def test_plan_arrays_accepts_dicts():
    plan = planner.plan(_short_request())
    a = ps.plan_arrays(plan.model_dump(mode="json"))
    assert a["pose"].shape == (301, 3) and np.all(np.isfinite(a["phi1"]))
    np.testing.assert_array_equal(a["phi1"], plan.array("phi1"))


def _short_request():
    from controller.simulate import PAPER_REQUEST

    req = json.loads(json.dumps(PAPER_REQUEST))
    req["trajectory"]["duration"] = 0.3
    return req


def test_in_process_planner_drives_a_run():
    req = _short_request()
    from dataclasses import replace

    from controller.simulate import preset, run

    r = run(replace(preset("paper"), request=req, duration=0.2), ps.InProcessPlanSource(),
            progress=False)
    assert r.metrics["slip_events"] == 0


def test_http_plan_source_parses_a_real_plan():
    req = _short_request()
    plan = planner.plan(req)
    body = plan.model_dump(mode="json")
    client = httpx.Client(transport=httpx.MockTransport(
        lambda request: httpx.Response(200, json=body)))
    got = ps.HttpPlanSource("http://svc", client=client).get_plan(req)
    np.testing.assert_array_equal(ps.plan_arrays(got)["phi1"], ps.plan_arrays(plan)["phi1"])


def test_http_plan_source_names_a_reply_that_is_not_json_and_leaves_a_given_client_open():
    client = httpx.Client(transport=httpx.MockTransport(
        lambda request: httpx.Response(200, content=b"<html>proxy error</html>")))
    with (ps.HttpPlanSource("http://svc", client=client) as src,
          pytest.raises(ps.PlanSourceError, match="reply is not JSON")):
        src.get_plan(_short_request())
    assert not client.is_closed  # the caller's client is the caller's to close


def test_http_plan_source_asks_for_npz_and_decodes_by_content_type():
    from planner.encoding import MEDIA_TYPES, encode_plan

    req = _short_request()
    plan = planner.plan(req)
    seen = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append((request.headers["accept"], request.headers["accept-encoding"]))
        return httpx.Response(200, content=encode_plan(plan, "npz"),
                              headers={"content-type": MEDIA_TYPES["npz"]})

    client = httpx.Client(transport=httpx.MockTransport(handler))
    got = ps.HttpPlanSource("http://svc", client=client).get_plan(req)
    assert seen == [("application/x-npz", "identity")]
    for k, v in ps.plan_arrays(plan).items():
        np.testing.assert_array_equal(ps.plan_arrays(got)[k], v, err_msg=k)
    corrupt = httpx.Client(transport=httpx.MockTransport(lambda request: httpx.Response(
        200, content=b"PK\x03\x04 not a zip", headers={"content-type": MEDIA_TYPES["npz"]})))
    with pytest.raises(ps.PlanSourceError, match="reply is not a npz plan"):
        ps.HttpPlanSource("http://svc", client=corrupt).get_plan(req)
    with pytest.raises(ps.PlanSourceError, match="fmt: 'csv' is not one of npz, arrow, json"):
        ps.HttpPlanSource("http://svc", fmt="csv")
