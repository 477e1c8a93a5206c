"""The closed-form backend (planner/backends/closed_form.py) on small batches, quietly.

Written against the mutants of `make mutate` that survived: any chunk size gives the same
answers (a pass of one sample is allowed), a batch mixing feasible, infeasible and
nearly coincident contacts raises no floating-point warning, and the balance of
Eqs. (29)-(30) holds to round-off even where A A' is ill-conditioned.
"""

import warnings

import numpy as np
import pytest

from planner.backends.closed_form import ClosedForm
from planner.errors import ProblemError
from planner.force_problem import build_problem, residuals


def _batch():
    pts = np.array([[[-0.1, 0.0], [0.1, 0.0]], [[-0.1, 0.0], [0.1, 0.0]],
                    [[-1e-5, 0.0], [1e-5, 1e-6]], [[-0.1, 0.0], [0.1, 0.0]]])
    nrm = np.array([[[1.0, 0.2], [-1.0, 0.3]], [[0.0, 1.0], [0.0, 1.0]],
                    [[1.0, 0.0], [-1.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]]])
    force = np.array([[0.0, 2.0], [0.0, -2.0], [0.0, 1.0], [0.0, 0.0]])
    moment = np.array([[0.01], [0.0], [0.0], [0.0]])
    return build_problem(pts, nrm, np.full(2, 0.6), force, moment,
                         critical_force=np.array([1.0, 1.0, 3.0, 0.0]))


def test_closed_form_is_quiet_chunk_free_and_balanced():
    problem = _batch()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sol = ClosedForm().solve(problem)
        one = ClosedForm(chunk_size=1).solve(problem)
    np.testing.assert_array_equal(one.x, sol.x)
    assert one.status.tolist() == sol.status.tolist()
    assert sol.status[1] == "infeasible" and sol.status[0] == "optimal"
    ok = sol.status == "optimal"
    bal, viol = residuals(problem, np.nan_to_num(sol.x))
    assert ok[2] and bal[2] < 1e-12 and viol[ok].max() < 1e-9
    with pytest.raises(ValueError, match="chunk_size must be positive or None, got 0"):
        ClosedForm(chunk_size=0)


def test_frictionless_palms_squeeze_by_eq_37_and_drop_a_weight_quietly():
    """mu = 0 on palms facing each other along e12: the cone edges are parallel to the
    squeeze (G N = 0, the 'flat' rows), so 0/0 and c/0 arise and must stay silent. A pull
    along e12 is held by Eq. (37), f_1.e12 = f_cc^d + |c| + c (c = f_m1.e12 = F/2, by hand);
    a weight or a moment needs friction and is infeasible."""
    pts = np.tile([[-0.1, 0.0], [0.1, 0.0]], (4, 1, 1))
    nrm = np.tile([[1.0, 0.0], [-1.0, 0.0]], (4, 1, 1))
    force = np.array([[2.0, 0.0], [-3.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    moment = np.array([[0.0], [0.0], [0.0], [0.05]])
    problem = build_problem(pts, nrm, np.zeros(2), force, moment,
                            critical_force=np.array([1.0, 0.5, 1.0, 1.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sol = ClosedForm().solve(problem)
    assert sol.status.tolist() == ["optimal", "optimal", "infeasible", "infeasible"]
    for i, F, fcc in ((0, 2.0, 1.0), (1, -3.0, 0.5)):
        c = F / 2
        f1 = fcc + abs(c) + c  # Eq. (37)
        np.testing.assert_allclose(sol.x[i], [f1, 0.0, F - f1, 0.0], atol=1e-12)
    assert np.isnan(sol.x[2:]).all()


def test_closed_form_supports_planar_pairs_and_its_own_objectives_only():
    cf = ClosedForm()
    assert cf.supports(2, 2) is None and cf.supports(2, 2, "max_margin") is None
    assert cf.supports(2, 2, "weighted") == (
        "closed-form does not take the objective 'weighted' (it takes max_margin, min_norm)")
    assert "this one has 3 contacts in 2D" in cf.supports(2, 3)
    assert "this one has 2 contacts in 3D" in cf.supports(3, 2)


def test_a_set_point_at_the_largest_squeeze_the_cone_allows_is_still_feasible():
    """Palm 1 tilted up by a = 0.4 rad, palm 2 facing it, a 2 N lift, mu = 0.25: each palm
    carries (s, 1) N, and palm 1's cone allows squeezes up to s = cot(a - atan(mu)) (its
    lower edge, by hand). With f_cc^d exactly that, the interval of squeezes is one point
    (lo = hi up to round-off): feasible, palm 1 on its edge; 1e-9 more is infeasible."""
    a, mu = 0.4, 0.25
    pts = np.array([[[-0.1, 0.0], [0.1, 0.0]]] * 2)
    nrm = np.array([[[np.cos(a), np.sin(a)], [-1.0, 0.0]]] * 2)
    s = 1.0 / np.tan(a - np.arctan(mu))
    problem = build_problem(pts, nrm, np.full(2, mu), np.array([[0.0, 2.0]] * 2),
                            np.zeros((2, 1)), critical_force=np.array([s, s * (1 + 1e-9)]))
    sol = ClosedForm().solve(problem)
    assert sol.status.tolist() == ["optimal", "infeasible"]
    np.testing.assert_allclose(sol.x[0], [s, 1.0, -s, 1.0], rtol=1e-12)
    f1 = sol.x[0, :2]
    assert np.arctan2(f1[1], f1[0]) == pytest.approx(a - np.arctan(mu), abs=1e-12)


def test_closed_form_refuses_a_null_space_of_another_dimension_by_field():
    """Three planar palms: 6 forces, 3 balance rows, a null space of dimension 3."""
    pts = np.array([[[-0.1, 0.0], [0.1, 0.0], [0.0, 0.1]]])
    nrm = np.array([[[1.0, 0.0], [-1.0, 0.0], [0.0, -1.0]]])
    problem = build_problem(pts, nrm, np.full(3, 0.5), np.array([[0.0, 1.0]]), np.zeros((1, 1)))
    with pytest.raises(ProblemError) as err:
        ClosedForm().solve(problem)
    assert err.value.field == "contacts"
    assert err.value.message == ("closed-form solves problems with a one-dimensional null space "
                                 "(planar two-contact allocation); this one has 3")


def test_palms_under_a_ridge_spread_apart_by_the_least_the_cones_need():
    """No set-point (no critical rows): palms below the object at (-+0.1, 0), normals tilted
    outward by a = 0.5 rad, lifting 2 N with mu = 0.3 < tan(a). The equal split (0, 1) N
    lies outside both cones, so the least internal force is a spread, f_1 = (-s, 1),
    f_2 = (s, 1) with s = tan(a - atan(mu)) (each force on its cone's inner edge, by hand):
    the squeeze interval's other end (lambda >= lo, not <= hi) binds."""
    a, mu = 0.5, 0.3
    pts = np.array([[[-0.1, 0.0], [0.1, 0.0]]])
    nrm = np.array([[[-np.sin(a), np.cos(a)], [np.sin(a), np.cos(a)]]])
    problem = build_problem(pts, nrm, np.full(2, mu), np.array([[0.0, 2.0]]), np.zeros((1, 1)))
    sol = ClosedForm().solve(problem)
    s = np.tan(a - np.arctan(mu))
    assert sol.status.tolist() == ["optimal"]
    np.testing.assert_allclose(sol.x[0], [-s, 1.0, s, 1.0], rtol=1e-12)
