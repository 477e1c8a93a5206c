"""The rolling-contacts CLI (plan, compare, backends) and request validation."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import planner
from planner.cli import main
from planner.errors import ProblemError
from planner.models import Plan, dump_plan_json


@pytest.fixture
def short_file(tmp_path, short_request):
    p = tmp_path / "short.json"
    p.write_text(json.dumps(short_request))
    return p


def test_plan_writes_the_same_plan_as_python(short_file, short_request, tmp_path, capsys):
    out = tmp_path / "plan.json"
    assert main(["plan", str(short_file), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "status            optimal" in text and "force closure     51/51" in text
    on_disk = Plan.model_validate_json(out.read_bytes())
    in_python = planner.plan(short_request)
    for name in ("phi1", "phi2", "phi1_dot", "f1", "f2", "f_cc", "contact1"):
        np.testing.assert_array_equal(on_disk.array(name), in_python.array(name))
    assert on_disk.sample_status.tolist() == in_python.sample_status.tolist()


def test_dump_plan_json_equals_pydantic_serializer(short_request):
    p = planner.plan(short_request)
    assert json.loads(dump_plan_json(p)) == json.loads(p.model_dump_json())


def test_compare_json_has_the_documented_fields(short_file, capsys):
    assert main(["compare", str(short_file), "--json",
                 "--backends", "closed-form,batched:osqp,qpsolvers:quadprog"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["reference"] == "closed-form"
    keys = {"name", "status", "build_time_s", "solve_time_s", "iterations",
            "max_force_deviation_n", "max_balance_residual", "max_cone_violation"}
    assert [b["name"] for b in doc["backends"]] == ["closed-form", "batched:osqp", "qpsolvers:quadprog"]
    for b in doc["backends"]:
        assert keys <= set(b)
        assert b["max_force_deviation_n"] <= 1e-6


def test_compare_table(short_file, capsys):
    assert main(["compare", str(short_file), "--backends", "closed-form,batched:clarabel"]) == 0
    out = capsys.readouterr().out
    assert "batched:clarabel" in out and "max dev N" in out


def test_unknown_backend_is_a_clear_error(short_file, capsys):
    assert main(["plan", str(short_file), "--backend", "nope"]) == 2
    err = capsys.readouterr().err
    assert "backend 'nope' is not installed" in err and "closed-form" in err


def test_bad_request_names_the_field(tmp_path, short_request, capsys):
    short_request["object"]["mass"] = -1
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(short_request))
    assert main(["plan", str(p)]) == 2
    assert "object.mass" in capsys.readouterr().err


def test_console_script_is_installed():
    """The installed ``rolling-contacts`` command (pyproject's entry point), every subcommand."""
    exe = Path(sys.executable).with_name("rolling-contacts")
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True, check=True,
                         timeout=120).stdout
    assert out.startswith("usage: rolling-contacts")
    for command in ("plan", "compare", "backends", "animate", "mjcf", "serve", "simulate",
                    "sweep"):
        assert f"\n    {command} " in out, command


@pytest.mark.parametrize(("patch", "field"), [
    ({"object": {"mass": 0}}, "object.mass"),
    ({"object": {"shape": {"kind": "circle", "radius": float("nan")}}}, "object.shape.circle.radius"),
    ({"friction_coefficient": -0.1}, "friction_coefficient"),
    ({"critical_force": [1.0, 2.0]}, "critical_force"),
    ({"trajectory": {"kind": "samples", "t": [0, 1, 1, 2, 3, 4], "x": [0] * 6, "y": [0] * 6,
                     "phi": [0] * 6}}, "t"),
    ({"trajectory": {"kind": "samples", "t": [0, 1, 2, 3, 4, 5], "x": [0] * 5, "y": [0] * 6,
                     "phi": [0] * 6}}, "x"),
    ({"trajectory": {"kind": "sinusoid", "duration": float("inf")}}, "trajectory.sinusoid.duration"),
    ({"external_wrench": [1.0, 2.0]}, "external_wrench"),
    ({"gravity": [0.0, float("-inf")]}, "gravity"),
])
def test_bad_input_is_a_problem_error_naming_the_field(short_request, patch, field):
    req = {**short_request, **patch}
    with pytest.raises(ProblemError) as exc:
        planner.plan(req)
    assert field in str(exc.value)


def test_infeasible_plan_is_an_answer_with_a_diagnosis():
    """A ball spun hard (m_r large) with mu = 0.05: friction cannot supply the moment.

    At planned contacts of a circle the forces lie on the normals unless m_r != 0;
    then the minimax contacts still need friction, more than mu = 0.05 allows.
    The plan is an answer: finite numbers, per-sample statuses and a diagnosis.
    """
    n = 21
    t = np.linspace(0, 0.2, n)
    req = {"friction_coefficient": 0.05, "critical_force": 5.0,
           "trajectory": {"kind": "samples", "t": t.tolist(), "x": [0.2] * n, "y": [0.3] * n,
                          "phi": (2.0 * np.sin(2 * np.pi * 5 * t)).tolist()}}
    p = planner.plan(req)
    assert p.status.value == "infeasible"
    assert "infeasible" in p.sample_status.tolist()
    d = p.diagnosis
    assert d is not None and d.contact in (0, 1) and "friction" in d.constraint
    assert d.violation > 0 and d.sample is not None and p.sample_status[d.sample] == "infeasible"
    for name in ("f1", "f2", "phi1", "friction_angle1", "f_cc"):
        assert np.all(np.isfinite(p.array(name)))
    json.loads(dump_plan_json(p))  # serialisable, no NaN


def test_examples_paper_json_is_the_papers_request(paper_request):
    from planner.paper import paper_request as canonical

    assert paper_request == canonical()


def test_plan_summary_is_over_feasible_samples_and_names_the_warnings(tmp_path, capsys):
    """Issue 7, honest summaries: a plan out of reach reports no zero-filled 'results'."""
    from planner.cli import main

    req = tmp_path / "far.json"
    req.write_text(json.dumps({"trajectory": {"kind": "sinusoid", "y": 0.6, "duration": 0.5,
                                              "rate": 100}}))
    assert main(["plan", str(req)]) == 3  # the arms cannot carry it out
    out = capsys.readouterr().out
    assert "status            unreachable" in out
    assert "0 feasible, 51 not" in out and "no feasible sample" in out
    assert "max |friction angle|" not in out  # no statistics of zero-filled samples
    assert "warning           unreachable: 51 of 51 samples" in out
    assert "arm 1 out of reach at t = 0 s (sample 0)" in out


def test_plan_summary_counts_force_closure_over_feasible_samples(tmp_path, capsys):
    from planner.cli import main

    req = tmp_path / "paper_short.json"
    req.write_text(json.dumps({"trajectory": {"kind": "sinusoid", "duration": 0.5, "rate": 100}}))
    assert main(["plan", str(req)]) == 0
    out = capsys.readouterr().out
    assert "51 feasible" in out and "force closure     51/51 feasible samples" in out
