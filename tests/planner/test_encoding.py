"""Binary plan encodings (npz, Arrow IPC) carry every column of the JSON plan, bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest

import planner
from planner.encoding import (
    decode_arrow_columns,
    decode_npz_columns,
    decode_plan,
    encode_plan,
    format_from_path,
)
from planner.models import Plan, dump_plan_json
from planner.paper import paper_request

FORMATS = ["npz", "arrow", "json"]
# one worker plans and writes the paper plan (module fixtures), not each of the two
pytestmark = pytest.mark.xdist_group("planner-encoding")


@pytest.fixture(scope="module")
def paper_plan() -> Plan:
    return planner.plan(paper_request())


@pytest.fixture(scope="module")
def paper_json(paper_plan) -> str:
    """The paper plan's JSON document (9.5 MB), written once for the module."""
    return dump_plan_json(paper_plan)


@pytest.fixture(scope="module")
def paper_json_keys(paper_json) -> set[str]:
    """The top-level keys of the paper plan's JSON document (parsed once for the module)."""
    return set(json.loads(paper_json))


@pytest.fixture(scope="module")
def infeasible_plan() -> Plan:
    """A ball spun hard with mu = 0.05: friction cannot supply the moment (infeasible samples)."""
    n = 21
    t = np.linspace(0, 0.2, n)
    plan = planner.plan({
        "friction_coefficient": 0.05, "critical_force": 5.0,
        "trajectory": {"kind": "samples", "t": t.tolist(), "x": [0.2] * n, "y": [0.3] * n,
                       "phi": (2.0 * np.sin(2 * np.pi * 5 * t)).tolist()}})
    assert plan.diagnosis is not None and len(set(plan.sample_status.tolist())) > 1
    return plan


def _assert_same(a: Plan, b: Plan, skip: tuple[str, ...] = ()) -> None:
    for name in Plan.model_fields:
        if name in skip:
            continue
        va, vb = getattr(a, name), getattr(b, name)
        if isinstance(va, np.ndarray):
            assert vb.dtype.kind == va.dtype.kind, name
            assert vb.shape == va.shape, name
            assert np.array_equal(va, vb), name
        else:
            assert va == vb, name


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_is_bit_identical(paper_plan, paper_json, fmt):
    back = decode_plan(encode_plan(paper_plan, fmt), fmt)
    _assert_same(paper_plan, back)
    # and the decoded plan writes the same JSON, byte for byte
    assert dump_plan_json(back) == paper_json


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_keeps_statuses_and_diagnosis(infeasible_plan, fmt):
    back = decode_plan(encode_plan(infeasible_plan, fmt), fmt)
    _assert_same(infeasible_plan, back)


@pytest.mark.parametrize("decode", [decode_npz_columns, decode_arrow_columns])
def test_columns_have_json_dtypes_and_shapes(paper_plan, paper_json_keys, decode):
    fmt = "npz" if decode is decode_npz_columns else "arrow"
    columns, meta = decode(encode_plan(paper_plan, fmt))
    n = paper_plan.t.shape[0]
    assert columns["t"].dtype == np.float64 and columns["t"].shape == (n,)
    assert columns["pose"].shape == (n, 3) and columns["f1"].shape == (n, 2)
    assert columns["force_closure"].dtype == np.bool_
    assert columns["sample_status"].dtype.kind == "U"
    assert meta["status"] == paper_plan.status.value
    # the JSON document has the same keys: columns + metadata
    assert set(columns) | set(meta) == paper_json_keys


def test_binary_is_smaller_than_json(paper_plan):
    size = {fmt: len(encode_plan(paper_plan, fmt)) for fmt in FORMATS}
    assert size["npz"] < size["json"] / 1.5 and size["arrow"] < size["json"] / 1.5


def test_unknown_format_is_named():
    with pytest.raises(ValueError, match="format: 'xml'"):
        encode_plan(None, "xml")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("path", "fmt"),
    [("plan.json", "json"), ("plan.NPZ", "npz"), ("p.arrow", "arrow"), ("p", "json")],
)
def test_format_from_path(path, fmt):
    assert format_from_path(path) == fmt


@pytest.mark.parametrize("suffix", [".npz", ".arrow"])
def test_cli_writes_binary_plans_by_suffix(tmp_path, suffix):
    """`rolling-contacts plan REQ -o plan.npz|plan.arrow` equals the in-process plan."""
    from planner.cli import main

    req = tmp_path / "req.json"
    n = 41
    t = np.linspace(0.0, 0.4, n)
    doc = {"trajectory": {"kind": "samples", "t": t.tolist(), "x": (0.2 + 0.05 * t).tolist(),
                          "y": [0.3] * n, "phi": [0.0] * n}}
    req.write_text(json.dumps(doc))
    out = tmp_path / f"plan{suffix}"
    assert main(["plan", str(req), "-o", str(out)]) == 0
    fmt = format_from_path(str(out))
    back = decode_plan(out.read_bytes(), fmt)
    _assert_same(back, planner.plan(doc), skip=("solver",))  # solver timings differ per run
    assert back.solver.backend == "closed-form"
