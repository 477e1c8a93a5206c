"""The infeasibility diagnosis (planner/diagnosis.py) on loads that must pull, by hand.

Written against the mutants of `make mutate` that survived: palms under a load that pulls
them off (every cone row of Eqs. (15)-(16) is violated by a known amount, so the binding
row and its shortfall follow by hand), the elastic problem's rows, price and labels, and
the texts of the diagnoses.
"""

import numpy as np
import pytest

from planner import diagnosis
from planner.errors import ProblemError
from planner.force_problem import build_problem

PTS = np.array([[-0.1, 0.0], [0.1, 0.0]])
UP = np.array([[0.0, 1.0], [0.0, 1.0]])  # both palms below, pushing up


def _pulled(fmin=0.1):
    """Two samples: sample 0 is pulled down by 2 N (infeasible), sample 1 held up."""
    return build_problem(np.array([PTS, PTS]), np.array([UP, UP]), np.full(2, 0.5),
                         np.array([[0.0, -2.0], [0.0, 2.0]]), np.zeros((2, 1)),
                         min_normal_force=fmin)


def test_a_pulling_load_binds_the_unilateral_row_by_the_pull_plus_the_margin():
    """f_1 = f_2 = (0, -1) N (the even split the regulariser picks among the L1 optima):
    Eq. (15) with f_min = 0.1 N is short by 1.1 N at each contact, each edge of Eq. (16)
    by mu |f_y| = 0.5 N; the tie between the contacts goes to the first."""
    problem = _pulled()
    d = diagnosis.diagnose(problem)  # sample 0 by default
    assert (d.contact, d.constraint) == (0, "unilateral (15)")
    assert d.violation == pytest.approx(1.1, rel=1e-4)
    assert d.message == ("infeasible: at contact 0 the constraint 'unilateral (15)' cannot be "
                         "met; the least total violation leaves it short by 1.1 N")
    assert diagnosis.diagnose(problem, 1) is None
    with pytest.raises(ProblemError) as exc:
        diagnosis.diagnose(problem, 0, backend="qpsolvers:quadprog")
    assert exc.value.field == "backend"
    assert exc.value.message == "qpsolvers:quadprog cannot solve the elastic (conic) problem"


def test_the_dearest_cone_binds_in_a_spatial_grasp():
    """Three palms under a centred 3 N pull: balance fixes f_z = -1 N at each, so the
    second-order cone of contact k is short by mu_k (1, 1, 3) and Eq. (15) by 1 N."""
    ang = 2 * np.pi * np.arange(3) / 3
    pts = np.column_stack([0.1 * np.cos(ang), 0.1 * np.sin(ang), np.zeros(3)])[None]
    problem = build_problem(pts, np.tile([0.0, 0.0, 1.0], (1, 3, 1)), np.array([1.0, 1.0, 3.0]),
                            np.array([[0.0, 0.0, -3.0]]), np.zeros((1, 3)))
    d = diagnosis.diagnose(problem, 0)
    assert (d.contact, d.constraint) == (2, "friction cone (16)")
    assert d.violation == pytest.approx(3.0, rel=1e-4)


def test_elastic_problem_rows_price_and_labels_by_hand():
    problem = _pulled(fmin=0.1)
    e = diagnosis.elastic_problem(problem)  # sample 0 by default
    n, p = problem.n, problem.G.shape[1]
    assert (n, p) == (4, 6) and e.size == 1 and e.n == n + p
    np.testing.assert_array_equal(e.b, problem.b[:1])
    np.testing.assert_array_equal(e.G[0, :p, :n], problem.G[0])
    np.testing.assert_array_equal(e.G[0, :p, n:], -np.eye(p))
    np.testing.assert_array_equal(e.h[0, :p], problem.h[0])
    weight = diagnosis.ELASTIC_WEIGHT * (1.0 + 2.0 + 0.1)  # 1 + max|b| + max|h|
    assert e.q.shape == (1, n + p)
    np.testing.assert_allclose(e.q[0], np.r_[np.zeros(n), np.full(p, weight)])
    assert e.row_labels == problem.row_labels + [(None, "slack >= 0")] * p
    assert (e.soc_labels, e.dim, e.contacts, e.cone, e.facets) == ([], 2, 2, "linear-exact", None)
    spatial = build_problem(np.array([[[-0.1, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]]),
                            np.tile([0.0, 0.0, 1.0], (1, 3, 1)), np.full(3, 0.5),
                            np.array([[0.0, 0.0, 0.5]]), np.zeros((1, 3)))
    es = diagnosis.elastic_problem(spatial)
    Q = 3
    assert es.soc_labels == spatial.soc_labels and es.C.shape == (1, Q, 2, 9 + 3 + Q)
    assert es.row_labels == spatial.row_labels + [(None, "slack >= 0")] * (3 + Q)
    np.testing.assert_array_equal(es.c[0, :, 9 + 3:], np.eye(Q))  # s_q on its own cone
    pyramid = build_problem(spatial.points, spatial.normals, np.full(3, 0.5),
                            np.array([[0.0, 0.0, 0.5]]), np.zeros((1, 3)), cone="pyramid",
                            facets=6)
    assert diagnosis.elastic_problem(pyramid).facets == 6


def test_balance_diagnoses_say_why_in_words():
    pts = np.array([[[-0.1, 0, 0], [0.1, 0, 0]], [[0.1, 0, 0], [0.1, 0, 0]]])
    nrm = np.array([[[1.0, 0, 0], [-1.0, 0, 0]], [[-1.0, 0, 0], [-1.0, 0, 0]]])
    degenerate = build_problem(pts, nrm, np.full(2, 0.5), np.array([[0, 0, 2.0]] * 2),
                               np.zeros((2, 3)), cone="pyramid")
    d = diagnosis.diagnose(degenerate, 1)
    assert (d.contact, d.constraint, d.violation) == (None, "wrench balance (29)-(30)", 0.0)
    assert d.message == ("degenerate contact geometry: the balance equations lose rank here "
                         "(the contacts coincide, as in Figure 5(b)), so no force allocation "
                         "is defined")
    bad = build_problem(pts[:1], nrm[:1], np.full(2, 0.5), np.array([[0, 0, 2.0]]),
                        np.array([[0.3, 0.0, 0.0]]), cone="pyramid")
    d = diagnosis.diagnose(bad, 0)
    assert (d.contact, d.constraint) == (None, "wrench balance (29)-(30)")
    assert d.violation == pytest.approx(0.3)
    assert d.message == ("point contacts cannot balance this wrench: its moment about the "
                         "line through the contacts is off by 0.3 (N, N m)")
