"""The infeasibility diagnosis on every conic backend, bad input as PlannerError, one field path."""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner.backends import available_backends, get_backend
from planner.diagnosis import diagnose, elastic_problem, socp_backend
from planner.errors import PlannerError, ProblemError, deepest_error, field_path, is_union_label
from planner.force_problem import build_problem, residuals

SOC = [b for b in available_backends() if get_backend(b).capabilities.socp]

CRADLE = {  # normals 60 deg up, mu = 0.1: Eq. (17) fails, f_cc^d = 10 N unreachable
    "contacts": [
        {"point": [-0.05, -0.0866], "normal": [0.5, 0.866], "friction_coefficient": 0.1},
        {"point": [0.05, -0.0866], "normal": [-0.5, 0.866], "friction_coefficient": 0.1},
    ],
    "force": [0.0, 4.2], "moment": 0.0, "critical_force": 10.0,
}
PALMS_UNDER = {  # three palms under a sphere cannot pull it down, Eq. (15)
    "contacts": [
        {"point": [0.03, 0, -0.095], "normal": [-0.3, 0, 1], "friction_coefficient": 0.3},
        {"point": [-0.015, 0.026, -0.095], "normal": [0.15, -0.26, 1], "friction_coefficient": 0.3},
        {"point": [-0.015, -0.026, -0.095], "normal": [0.15, 0.26, 1], "friction_coefficient": 0.3},
    ],
    "force": [0.0, 0.0, -5.0], "moment": [0.0, 0.0, 0.0], "min_normal_force": 0.5,
}


def _problem(req):
    from planner.allocation import problem_from_request
    from planner.models import AllocationRequest

    return problem_from_request(AllocationRequest.model_validate(req), get_backend("cvxpy:CLARABEL"))


@pytest.mark.parametrize("name", SOC)
@pytest.mark.parametrize("req", [CRADLE, PALMS_UNDER], ids=["cradle-2d", "palms-3d"])
def test_diagnosis_is_the_same_on_every_conic_backend(name, req):
    """The elastic problem is an ordinary problem: every SOCP backend finds the same binding
    row (ties broken the same way) and the same least violation (SCS within 1e-4 N)."""
    prob = _problem(req)
    ref = diagnose(prob, 0, backend="cvxpy:CLARABEL")
    got = diagnose(prob, 0, backend=name)
    assert ref is not None and got is not None
    assert (got.contact, got.constraint) == (ref.contact, ref.constraint), name
    assert got.violation == pytest.approx(ref.violation, abs=1e-4 if "SCS" in name else 1e-6)


def test_the_elastic_answer_balances_and_its_slacks_close_every_row():
    """Balance is exact (Eqs. (29)-(30)); with the slacks added every row and cone holds."""
    prob = _problem(PALMS_UNDER)
    el = elastic_problem(prob, 0)
    sol = socp_backend().solve(el)
    bal, viol = residuals(el, sol.x)
    assert bal[0] <= 1e-8 and viol[0] <= 1e-8
    n = prob.n
    bal0, viol0 = residuals(prob, sol.x[:, :n])
    assert bal0[0] <= 1e-8 and viol0[0] > 0.1  # the forces alone violate Eq. (15)
    assert np.all(sol.x[0, n:] >= -1e-9)
    # the least total violation is the same on every conic backend
    totals = [get_backend(b).solve(el).x[0, n:].sum() for b in SOC]
    np.testing.assert_allclose(totals, totals[0], rtol=1e-6)


def test_cradle_violation_is_the_friction_shortfall():
    """f_1.e12 >= 10 N with |f_t| <= 0.1 f_n at 60 deg: the least total slack, by hand.

    With e12 = x, normal n1 = (0.5, 0.866): the edge row of Eq. (16) bounds the squeeze,
    so a nonzero slack is needed; the diagnosis names contact 0 or 1 and a friction edge.
    """
    d = planner.allocate(CRADLE).diagnosis
    assert d.contact in (0, 1) and "friction edge" in d.constraint
    assert d.violation == pytest.approx(6.9283, abs=1e-3)


def test_no_diagnosis_for_a_feasible_sample():
    req = {**CRADLE, "critical_force": 1.0,
           "contacts": [{**c, "friction_coefficient": 2.0} for c in CRADLE["contacts"]]}
    assert diagnose(_problem(req), 0) is None


def test_a_backend_without_cones_cannot_diagnose():
    with pytest.raises(ProblemError, match="elastic"):
        socp_backend("qpsolvers:quadprog")


# ----------------------------------------------------------------------------- bad input

GOOD = {"points": np.array([[[-0.1, 0.0], [0.1, 0.0]]]),
        "normals": np.array([[[1.0, 0], [-1.0, 0]]]), "mu": np.array([0.5, 0.5]),
        "force": np.array([[0.0, 4.2]]), "moment": np.zeros((1, 1))}


@pytest.mark.parametrize(("change", "field"), [
    ({"points": np.zeros((2, 2))}, "points"),
    ({"normals": np.zeros((1, 3, 2))}, "normals"),
    ({"normals": np.array([[[0.0, 0], [-1.0, 0]]])}, "normals"),
    ({"mu": np.array([-0.5, 0.5])}, "mu"),
    ({"force": np.array([[np.nan, 4.2]])}, "force"),
    ({"moment": np.zeros((1, 3))}, "moment"),
    ({"force": np.zeros((1, 5))}, ""),
])
def test_build_problem_names_the_bad_field(change, field):
    with pytest.raises(ProblemError) as exc:
        build_problem(**{**GOOD, **change})
    assert exc.value.field == field


def test_critical_force_needs_two_contacts_and_that_is_a_planner_error():
    pts = np.array([[[-0.1, 0.0], [0.1, 0.0], [0.0, -0.1]]])
    nrm = np.array([[[1.0, 0], [-1.0, 0], [0.0, 1.0]]])
    with pytest.raises(ProblemError, match="exactly two contacts"):
        build_problem(pts, nrm, np.full(3, 0.5), GOOD["force"], GOOD["moment"],
                      critical_force=np.array([1.0]))


def test_closed_form_refuses_a_linear_cost():
    prob = build_problem(**GOOD, critical_force=np.array([1.0]))
    el = elastic_problem(prob, 0)
    with pytest.raises(ProblemError, match="linear cost"):
        get_backend("closed-form").solve(el)


def test_compare_reports_a_failing_reference_as_a_row():
    """The reference runs inside the error handling: closed-form cannot take a 3D grasp."""
    rep = planner.compare(PALMS_UNDER, backends=["cvxpy:CLARABEL"], reference="closed-form")
    rows = {r.name: r for r in rep.backends}
    assert rows["closed-form"].status.value == "failed"
    assert "one-dimensional null space" in rows["closed-form"].error
    assert rows["cvxpy:CLARABEL"].status.is_infeasible
    assert rows["cvxpy:CLARABEL"].max_force_deviation_n is None


def test_every_planner_error_is_a_planner_error():
    with pytest.raises(PlannerError):
        planner.allocate({**CRADLE, "force": [0.0]})
    with pytest.raises(PlannerError):
        planner.allocate(CRADLE, backend="nope")


# ----------------------------------------------------------------------------- field paths

@pytest.mark.parametrize(("loc", "path"), [
    (("critical_force", "list[constrained-float]", 3), "critical_force.3"),
    (("critical_force", "constrained-float"), "critical_force"),
    (("object", "shape", "circle", "radius"), "object.shape.circle.radius"),
    (("external_wrench", "function-after[_check(), list[float]]", 0), "external_wrench.0"),
    (("gravity", "float"), "gravity"),
    (("contacts", 1, "point"), "contacts.1.point"),
])
def test_field_path_strips_union_labels_only(loc, path):
    assert field_path(loc) == path


def test_union_labels_are_not_field_names():
    from planner.models import AllocationRequest, PlanRequest

    for model in (PlanRequest, AllocationRequest):
        for name in model.model_fields:
            assert not is_union_label(name), name


def test_deepest_error_picks_the_branch_that_got_furthest():
    errs = [{"loc": ("critical_force", "constrained-float"), "msg": "not a number"},
            {"loc": ("critical_force", "list[constrained-float]", 2), "msg": "too big"}]
    assert deepest_error(errs)["msg"] == "too big"


def test_balance_and_cone_diagnoses_are_told_apart_in_one_batch():
    """3D pair: sample 1 asks a moment about e12 (balance), sample 2 has palm 2 facing away."""
    pts = np.array([[[-0.1, 0, 0], [0.1, 0, 0]]] * 3)
    nrm = np.array([[[1.0, 0, 0], [-1.0, 0, 0]]] * 2 + [[[1.0, 0, 0], [1.0, 0, 0]]])
    moment = np.array([[0.0, 0, 0], [0.3, 0, 0], [0.0, 0, 0]])
    prob = build_problem(pts, nrm, np.full(2, 0.5), np.array([[0, 0, 2.0]] * 3), moment,
                         critical_force=np.full(3, 5.0))
    assert diagnose(prob, 0) is None
    bal = diagnose(prob, 1)
    assert bal.contact is None and "balance" in bal.constraint
    assert bal.violation == pytest.approx(0.3, rel=1e-9)
    cone = diagnose(prob, 2)
    assert cone.contact in (0, 1) and "balance" not in cone.constraint and cone.violation > 1.0


def test_a_degenerate_sample_is_diagnosed_without_a_violation_amount():
    """Coincident contacts next to a proper grasp (rank is judged across the batch)."""
    pts = np.array([[[0.0, -0.11], [1e-12, -0.11]], [[-0.11, 0.0], [0.11, 0.0]]])
    nrm = np.array([[[0.0, 1.0], [0.0, 1.0]], [[1.0, 0.0], [-1.0, 0.0]]])
    prob = build_problem(pts, nrm, np.full(2, 0.5), np.array([[0.0, 4.2]] * 2),
                         np.array([[0.05], [0.0]]))
    assert prob.degenerate is not None and prob.degenerate[0]
    d = diagnose(prob, 0)
    assert d.contact is None and d.violation == 0.0 and "degenerate" in d.message
