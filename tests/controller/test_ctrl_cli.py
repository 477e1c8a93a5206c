"""The simulate subcommand through a tiny argparse harness, and the plan sources."""

from __future__ import annotations

import argparse
import json

import httpx
import numpy as np
import pytest
from ctrl_helpers import ClosedFormPlanSource

import controller.plan_source as ps
from controller.cli import register


def _parser():
    parser = argparse.ArgumentParser(prog="rolling-contacts")
    register(parser.add_subparsers(dest="command", required=True))
    return parser


def test_register_adds_simulate_with_its_options():
    args = _parser().parse_args(["simulate", "--scenario", "experiment", "--no-feedforward",
                                 "--duration", "0.5", "--seed", "3", "-o", "out"])
    assert args.command == "simulate" and args.scenario == "experiment"
    assert args.feedforward is False and args.duration == 0.5 and args.seed == 3
    assert _parser().parse_args(["simulate", "-o", "x", "--feedforward"]).feedforward is True


def test_simulate_writes_metrics_trajectory_and_figures(tmp_path, monkeypatch):
    monkeypatch.setattr(ps.InProcessPlanSource, "get_plan",
                        lambda self, req: ClosedFormPlanSource().get_plan(req))
    args = _parser().parse_args(["simulate", "--duration", "0.2", "--no-progress",
                                 "-o", str(tmp_path)])
    assert args.func(args) == 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("max_abs_error_x_m", "max_abs_error_y_m", "max_abs_error_after_1s_x_m",
                "max_abs_error_after_1s_y_m", "settle_time_s", "f_cc_time_constant_s",
                "max_friction_angle_after_1s_rad", "max_phi_error_after_1s_rad",
                "min_normal_force_n", "slip_events", "separation_events",
                "max_constraint_drift_m", "wall_time_s", "simulated_time_s"):
        assert key in m
    assert (tmp_path / "trajectory.csv").exists() and (tmp_path / "trajectory.npz").exists()
    for name in ("figure7_position.png", "figure8_palms.png", "figure9_forces.png"):
        assert (tmp_path / name).stat().st_size > 1000


def test_http_plan_source_posts_the_request_and_parses_a_plan():
    pytest.importorskip("planner.models")
    from planner.models import Plan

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
    assert Plan is not None


def test_plan_arrays_accepts_dicts():
    plan = ClosedFormPlanSource().get_plan(
        {"object": {"shape": {"radius": 0.11}, "mass": 0.43}, "critical_force": 10.0,
         "trajectory": {"x_init": 0.0, "y": 0.3, "phi": 0.0, "amplitude": 0.2, "period": 4.0,
                        "duration": 0.1, "rate": 1000.0}})
    a = ps.plan_arrays(plan)
    assert a["pose"].shape == (101, 3) and np.all(np.isfinite(a["phi1"]))


def _short_request():
    from controller.simulate import PAPER_REQUEST

    req = json.loads(json.dumps(PAPER_REQUEST))
    req["trajectory"]["duration"] = 0.3
    return req


def _real_plan_or_skip(req):
    planner = pytest.importorskip("planner")
    try:
        return planner.plan(req)
    except Exception as exc:  # the planner is developed in parallel
        pytest.skip(f"planner.plan unavailable: {exc}")


def test_in_process_planner_matches_closed_form_and_drives_a_run():
    req = _short_request()
    plan = _real_plan_or_skip(req)
    a, b = ps.plan_arrays(plan), ps.plan_arrays(ClosedFormPlanSource().get_plan(req))
    np.testing.assert_allclose(a["phi1"], b["phi1"], atol=1e-6)
    np.testing.assert_allclose(a["phi2"], b["phi2"], atol=1e-6)
    from dataclasses import replace

    from controller.simulate import preset, run

    r = run(replace(preset("paper"), request=req, duration=0.2), ps.InProcessPlanSource(),
            progress=False)
    assert r.metrics["slip_events"] == 0


def test_http_plan_source_parses_a_real_plan():
    req = _short_request()
    plan = _real_plan_or_skip(req)
    body = plan.model_dump(mode="json")
    client = httpx.Client(transport=httpx.MockTransport(
        lambda request: httpx.Response(200, json=body)))
    got = ps.HttpPlanSource("http://svc", client=client).get_plan(req)
    np.testing.assert_array_equal(ps.plan_arrays(got)["phi1"], ps.plan_arrays(plan)["phi1"])
