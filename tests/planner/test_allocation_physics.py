"""Physics of the allocation modules, each equation checked against an independent computation.

Friction cones (Eqs. (15)-(16)) against the Coulomb inequality itself; the balance rows
(Eqs. (29)-(30)) against np.cross on random forces; f_cc and the internal force
(Eqs. (18)-(20)) against their definitions; the closed form (Section 3.1, Eq. (37))
against the KKT conditions; the 3 x 3 kernels against LAPACK; the resultant
(Eqs. (29)-(30) and their rates) against finite differences of its own trajectory.
"""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner.backends import get_backend
from planner.force_problem import ForceProblem, build_problem, residuals
from planner.friction_cone import linear_cone_rows, pyramid_conservatism, tangent_basis
from planner.kernels import cross_matrix, det3, gram, solve3
from planner.resultant import resultant

RNG = np.random.default_rng(20261214)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ----------------------------------------------------------------------------- kernels


def test_kernels_match_lapack_and_numpy():
    M = RNG.normal(size=(50, 3, 3))
    b = RNG.normal(size=(50, 3))
    np.testing.assert_allclose(det3(M), np.linalg.det(M), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(solve3(M, b), np.linalg.solve(M, b[..., None])[..., 0],
                               rtol=1e-9, atol=1e-9)
    for m, n in ((3, 4), (5, 6), (6, 9)):
        A = RNG.normal(size=(7, m, n))
        np.testing.assert_allclose(gram(A), A @ A.transpose(0, 2, 1), rtol=1e-12, atol=1e-12)
    r, f = RNG.normal(size=(20, 3)), RNG.normal(size=(20, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", cross_matrix(r), f), np.cross(r, f),
                               atol=1e-14)
    r2, f2 = RNG.normal(size=(20, 2)), RNG.normal(size=(20, 2))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", cross_matrix(r2), f2)[:, 0],
                               r2[:, 0] * f2[:, 1] - r2[:, 1] * f2[:, 0], atol=1e-14)


def test_solve3_of_a_singular_matrix_is_not_finite():
    M = np.array([[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]]])
    assert not np.all(np.isfinite(solve3(M, np.ones((1, 3)))))


# ----------------------------------------------------------------------------- friction cone


@pytest.mark.parametrize("d", [2, 3])
def test_tangent_basis_is_orthonormal_and_normal_to_n(d):
    n = _unit(RNG.normal(size=(200, d)))
    n[:3] = np.eye(d)[:3] if d == 3 else np.eye(2)[[0, 1, 0]]  # both branches of the helper
    T = tangent_basis(n)
    assert T.shape == (200, d - 1, d)
    np.testing.assert_allclose(np.einsum("nkd,nd->nk", T, n), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.einsum("nkd,njd->nkj", T, T),
                               np.broadcast_to(np.eye(d - 1), (200, d - 1, d - 1)), atol=1e-14)
    if d == 2:  # right-handed: t = n rotated by +90 deg
        np.testing.assert_allclose(T[:, 0], np.stack([-n[:, 1], n[:, 0]], axis=1))
    else:
        np.testing.assert_allclose(np.cross(T[:, 0], T[:, 1]), n, atol=1e-14)


def test_eq15_16_planar_edges_are_exactly_the_coulomb_cone():
    """R f <= 0 if and only if |f_t| <= mu f . n (which implies f . n >= 0, Eq. (15))."""
    n = _unit(RNG.normal(size=(4000, 2)))
    mu = RNG.uniform(0.05, 2.0, size=4000)
    f = RNG.normal(size=(4000, 2))
    R, names = linear_cone_rows(n, mu, facets=8)
    assert names == ["friction edge + (16)", "friction edge - (16)"]
    inside_rows = np.all(np.einsum("nrd,nd->nr", R, f) <= 0.0, axis=1)
    fn = np.einsum("nd,nd->n", f, n)
    ft = np.abs(f[:, 0] * -n[:, 1] + f[:, 1] * n[:, 0])
    coulomb = ft <= mu * fn
    margin = np.abs(ft - mu * fn) > 1e-9
    np.testing.assert_array_equal(inside_rows[margin], coulomb[margin])
    assert 0.1 < coulomb.mean() < 0.9  # both outcomes exercised
    # each row is one edge: tight on f = n +- t / mu ... scaled so the edge has f.n = 1
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    for sign, row in ((+1, 0), (-1, 1)):
        edge = n + sign * mu[:, None] * t
        np.testing.assert_allclose(np.einsum("nd,nd->n", R[:, row], edge), 0.0, atol=1e-12)


@pytest.mark.parametrize("k", [4, 6, 8, 13])
def test_eq16_pyramid_is_inscribed_in_the_cone(k):
    """Vertices on the cone, facet midpoints inside by exactly the factor cos(pi / k)."""
    n = _unit(RNG.normal(size=(30, 3)))
    mu = RNG.uniform(0.2, 1.5, size=30)
    R, names = linear_cone_rows(n, mu, facets=k)
    assert len(names) == k and R.shape == (30, k, 3)
    T = tangent_basis(n)
    for j in range(k):
        edge_ang = 2 * np.pi * j / k  # vertex directions sit between facet normals
        dirs = np.cos(edge_ang) * T[:, 0] + np.sin(edge_ang) * T[:, 1]
        vertex = n + mu[:, None] * dirs  # on the exact cone, Eq. (16) with equality
        vals = np.einsum("nrd,nd->nr", R, vertex)
        assert np.all(vals <= 1e-12)
        assert np.all(np.abs(vals).min(axis=1) <= 1e-12)  # a vertex touches two facets
        mid_ang = 2 * np.pi * (j + 0.5) / k
        dirs = np.cos(mid_ang) * T[:, 0] + np.sin(mid_ang) * T[:, 1]
        on_facet = n + mu[:, None] * np.cos(np.pi / k) * dirs
        np.testing.assert_allclose(np.einsum("nd,nd->n", R[:, j], on_facet), 0.0, atol=1e-12)
    assert pyramid_conservatism(k) == pytest.approx(1 - np.cos(np.pi / k), abs=0)


# ----------------------------------------------------------------------------- the builder


def _planar(N=6, fcc=None, fmin=0.0, ref=None):
    ang = RNG.uniform(-0.5, 0.5, size=(N, 2)) + np.array([0.0, np.pi])
    n = -np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    pts = -0.11 * n
    return build_problem(pts, n, np.array([0.7, 0.5]), RNG.normal(size=(N, 2)) * 3,
                         RNG.normal(size=(N, 1)) * 0.1, ref, fcc, fmin)


def test_eq29_30_balance_rows_are_sum_of_forces_and_moments_about_the_reference():
    N, l = 5, 3
    pts, nrm = RNG.normal(size=(N, l, 3)), _unit(RNG.normal(size=(N, l, 3)))
    ref = RNG.normal(size=(N, 3))
    prob = build_problem(pts, nrm, np.full(l, 0.6), RNG.normal(size=(N, 3)),
                         RNG.normal(size=(N, 3)), ref)
    f = RNG.normal(size=(N, l, 3))
    Ax = np.einsum("nmk,nk->nm", prob.A, f.reshape(N, -1))
    np.testing.assert_allclose(Ax[:, :3], f.sum(axis=1), atol=1e-12)  # Eq. (29)
    moment = np.cross(pts - ref[:, None], f).sum(axis=1)  # Eq. (30)
    np.testing.assert_allclose(Ax[:, 3:], moment, atol=1e-12)
    assert prob.cone == "soc" and prob.facets is None and prob.C.shape == (N, l, 2, 9)


def test_eq15_16_soc_rows_are_the_coulomb_cone_and_the_unilateral_margin():
    N, l, fmin = 4, 3, 0.7
    pts, nrm = RNG.normal(size=(N, l, 3)), _unit(RNG.normal(size=(N, l, 3)))
    mu = RNG.uniform(0.2, 1.0, size=(N, l))
    prob = build_problem(pts, nrm, mu, np.zeros((N, 3)), np.zeros((N, 3)), min_normal_force=fmin)
    f = RNG.normal(size=(N, l, 3))
    x = f.reshape(N, -1)
    lhs = np.linalg.norm(np.einsum("nqik,nk->nqi", prob.C, x), axis=2)
    rhs = np.einsum("nqk,nk->nq", prob.c, x)
    fn = np.einsum("nld,nld->nl", f, nrm)
    ft = np.linalg.norm(f - fn[..., None] * nrm, axis=-1)
    np.testing.assert_allclose(lhs, ft, atol=1e-12)
    np.testing.assert_allclose(rhs, mu * fn, atol=1e-12)
    Gx = np.einsum("npk,nk->np", prob.G, x) - prob.h  # only the unilateral rows in 3D SOC
    np.testing.assert_allclose(Gx, fmin - fn, atol=1e-12)
    assert [lab for lab in prob.row_labels] == [(k, "unilateral (15)") for k in range(l)]


def test_eq19_33_34_critical_rows_bound_the_squeeze_from_both_sides():
    """f_1 . e12 >= f_cc^d and -f_2 . e12 >= f_cc^d, e12 the unit vector from contact 1 to 2."""
    pts = np.array([[[-0.1, 0.02], [0.1, -0.03]]] * 3)
    nrm = np.array([[[1.0, 0.1], [-1.0, 0.2]]] * 3)
    fcc = np.array([1.0, 2.0, 3.0])
    prob = build_problem(pts, nrm, np.array([0.7, 0.5]), np.zeros((3, 2)), np.zeros((3, 1)),
                         critical_force=fcc)
    labels = [lab for lab in prob.row_labels if "critical" in lab[1]]
    assert labels == [(0, "critical force f1.e12 >= f_cc (33)"),
                      (1, "critical force -f2.e12 >= f_cc (34)")]
    e12 = _unit(pts[0, 1] - pts[0, 0])
    f1, f2 = RNG.normal(size=(3, 2)), RNG.normal(size=(3, 2))
    Gx = np.einsum("npk,nk->np", prob.G[:, -2:], np.hstack([f1, f2])) - prob.h[:, -2:]
    np.testing.assert_allclose(Gx[:, 0], fcc - f1 @ e12, atol=1e-12)  # Eq. (33)
    np.testing.assert_allclose(Gx[:, 1], fcc + f2 @ e12, atol=1e-12)  # Eq. (34), sign of (19)


def test_the_planar_unilateral_rows_appear_only_with_a_margin():
    without, with_margin = _planar(fmin=0.0), _planar(fmin=0.5)
    assert with_margin.G.shape[1] == without.G.shape[1] + 2
    assert np.all(with_margin.h[:, -2:] == -0.5)


def test_two_spatial_contacts_lose_one_balance_row_and_a_bad_moment_is_inconsistent():
    """Two points cannot make a moment about the line through them: rank 5, not 6."""
    pts = np.array([[[-0.1, 0, 0], [0.1, 0, 0]]] * 2)
    nrm = np.array([[[1.0, 0, 0], [-1.0, 0, 0]]] * 2)
    moment = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
    prob = build_problem(pts, nrm, np.full(2, 0.5), np.array([[0, 0, 2.0]] * 2), moment,
                         critical_force=np.full(2, 5.0), cone="pyramid")
    assert prob.A.shape[1] == 5
    assert prob.infeasible_equalities[0] == 0.0
    assert prob.infeasible_equalities[1] == pytest.approx(0.3, rel=1e-9)
    for name in ("closed-form", "qpsolvers:quadprog"):  # n - m = 1: the closed form applies
        sol = get_backend(name).solve(prob)
        assert sol.status.tolist() == ["optimal", "infeasible"], name
        assert np.all(np.isfinite(sol.x[0])) and np.all(np.isnan(sol.x[1]))
        bal, _ = residuals(prob, np.nan_to_num(sol.x))
        assert bal[0] <= 1e-9 and bal[1] >= 0.3 - 1e-9


def test_residuals_measure_balance_and_the_worst_row():
    prob = _planar(N=1, fcc=np.array([2.0]))
    x = get_backend("closed-form").solve(prob).x
    bal, viol = residuals(prob, x)
    assert bal[0] <= 1e-12 and viol[0] <= 1e-12
    e = np.zeros_like(x)
    e[0, 0] = 0.25  # push f1 off balance by 0.25 N along x
    bal, viol = residuals(prob, x + e)
    assert bal[0] == pytest.approx(np.linalg.norm(prob.A[0] @ e[0]), rel=1e-12)
    assert viol[0] == pytest.approx(max(0.0, (prob.G[0] @ (x + e)[0] - prob.h[0]).max()))
    assert residuals(prob, x + 100 * e)[1][0] > 1.0  # pulled off the palm: far outside


def test_subset_and_sample_keep_every_field():
    prob = _planar(N=5, fcc=np.arange(1.0, 6.0))
    prob.infeasible_equalities = np.arange(5.0)
    prob.degenerate = np.array([True, False, True, False, False])
    prob.q = RNG.normal(size=(5, prob.n))
    idx = np.array([3, 0])
    sub = prob.subset(idx)
    for name in ("A", "b", "G", "h", "C", "c", "infeasible_equalities", "degenerate", "q"):
        np.testing.assert_array_equal(getattr(sub, name), getattr(prob, name)[idx])
    for name in ("row_labels", "soc_labels", "dim", "contacts", "cone", "facets"):
        assert getattr(sub, name) == getattr(prob, name)
    pyramid = build_problem(RNG.normal(size=(3, 3, 3)), _unit(RNG.normal(size=(3, 3, 3))),
                            np.full(3, 0.5), np.zeros((3, 3)), np.zeros((3, 3)), cone="pyramid",
                            facets=6)
    assert pyramid.subset(np.array([1])).facets == 6 and pyramid.sample(2).cone == "pyramid"
    one = prob.sample(2)
    assert one.size == 1 and one.n == prob.n
    np.testing.assert_array_equal(one.h, prob.h[2:3])
    assert one.degenerate.tolist() == [True]


# ----------------------------------------------------------------------------- closed form


def test_closed_form_meets_the_kkt_conditions_of_the_qp():
    """min 1/2 |f|^2 s.t. A f = b, G f <= h: f = A' y - G' z with z >= 0, z_i (G f - h)_i = 0."""
    prob = _planar(N=40, fcc=RNG.uniform(0.5, 6.0, size=40))
    sol = get_backend("closed-form").solve(prob)
    ok = sol.status == "optimal"
    assert ok.sum() >= 20
    for i in np.flatnonzero(ok):
        f, A, G, h = sol.x[i], prob.A[i], prob.G[i], prob.h[i]
        active = G @ f - h > -1e-9
        M = np.hstack([A.T, -G[active].T])
        mult, *_ = np.linalg.lstsq(M, f, rcond=None)
        np.testing.assert_allclose(M @ mult, f, atol=1e-8)  # stationarity
        assert np.all(mult[A.shape[0]:] >= -1e-8)  # dual feasibility
        assert np.all(G @ f - h <= 1e-9)  # primal feasibility


def test_eq37_critical_force_active_when_the_cones_allow():
    """With wide cones, f_1.e12 = f_cc^d + |c| + c, c = f_m1.e12 (the minimum-norm part)."""
    prob = build_problem(np.array([[[-0.1, 0.0], [0.1, 0.0]]]), np.array([[[1.0, 0], [-1.0, 0]]]),
                         np.array([2.0, 2.0]), np.array([[0.6, 4.2]]), np.zeros((1, 1)),
                         critical_force=np.array([3.0]))
    f = get_backend("closed-form").solve(prob).x[0].reshape(2, 2)
    e12 = np.array([1.0, 0.0])
    c = 0.5 * 0.6  # the minimum-norm split carries half the load on each palm along e12
    assert f[0] @ e12 == pytest.approx(3.0 + abs(c) + c, abs=1e-12)
    assert -f[1] @ e12 == pytest.approx(3.0, abs=1e-12)
    np.testing.assert_allclose(f.sum(axis=0), [0.6, 4.2], atol=1e-12)


def test_closed_form_infeasible_interval_and_a_flat_row():
    """lo > hi is infeasible; so is a row the null direction cannot move (a = 0, c < 0)."""
    narrow = build_problem(np.array([[[-0.1, 0.0], [0.1, 0.0]]]), np.array([[[1.0, 0], [-1.0, 0]]]),
                           np.array([0.1, 0.1]), np.array([[0.0, 4.2]]), np.zeros((1, 1)),
                           critical_force=np.array([1.0]))
    sol = get_backend("closed-form").solve(narrow)  # mu = 0.1 needs 21 N of squeeze: fine
    assert sol.status[0] == "optimal"
    lo, hi = sol.extras["lambda_interval"]
    assert lo[0] <= hi[0]
    flat = ForceProblem(narrow.A, narrow.b, np.zeros((1, 1, 4)), np.array([[-1.0]]),
                        narrow.C, narrow.c, [(0, "impossible")], [], 2, 2, "linear-exact")
    sol = get_backend("closed-form").solve(flat)
    assert sol.status[0] == "infeasible" and np.all(np.isnan(sol.x))
    tight = ForceProblem(narrow.A, narrow.b, np.zeros((1, 1, 4)), np.array([[0.0]]),
                         narrow.C, narrow.c, [(0, "0 <= 0")], [], 2, 2, "linear-exact")
    assert get_backend("closed-form").solve(tight).status[0] == "optimal"


# ----------------------------------------------------------------------------- Eqs. (18)-(20)


def test_eq18_19_20_critical_and_internal_force_of_an_allocation():
    req = {
        "contacts": [
            {"point": [-0.1, -0.02], "normal": [0.98, 0.2], "friction_coefficient": 0.8},
            {"point": [0.1, -0.02], "normal": [-0.98, 0.2], "friction_coefficient": 0.8},
        ],
        "force": [1.5, 4.2], "moment": 0.05, "critical_force": 2.0,
    }
    res = planner.allocate(req)
    f = np.array(res.forces)
    e12 = np.array([1.0, 0.0])
    a1, a2 = f[0] @ e12, -f[1] @ e12
    assert res.critical_force == pytest.approx(min(a1, a2), abs=1e-12)  # Eq. (19)
    assert res.critical_force == pytest.approx((a1 + a2 - abs(a1 - a2)) / 2, abs=1e-12)  # (20)
    assert res.critical_force == pytest.approx(2.0, abs=1e-9)  # set-point met, cones allow
    assert res.internal_force == pytest.approx((f[0] - f[1]) @ e12, abs=1e-12)  # Eq. (18)
    n = np.array([c["normal"] for c in req["contacts"]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(res.normal_forces, np.einsum("kd,kd->k", f, n), atol=1e-12)
    ft = np.abs(f[:, 0] * -n[:, 1] + f[:, 1] * n[:, 0])
    np.testing.assert_allclose(np.tan(res.friction_angles), ft / np.einsum("kd,kd->k", f, n),
                               rtol=1e-9)
    assert res.balance_residual <= 1e-12 and res.cone_violation <= 1e-12


# ----------------------------------------------------------------------------- resultant


def test_eq29_30_resultant_and_its_rates_agree_with_finite_differences():
    """f_r = m (r'' - g) - w_f, m_r = I phi'' - w_m along a polynomial motion and wrench."""
    t = np.linspace(0.0, 1.0, 2001)
    dt = t[1] - t[0]
    cp, cw = RNG.normal(size=(3, 7)), RNG.normal(size=(3, 4))
    pose_d = [np.stack([np.polyval(np.polyder(c, k) if k else c, t) for c in cp], axis=1)
              for k in range(5)]
    wrench_d = [np.stack([np.polyval(np.polyder(c, k) if k else c, t) for c in cw], axis=1)
                for k in range(3)]
    m, inertia, g = 0.43, 0.0035, np.array([0.3, -9.81])
    (f, fd, fdd), (mr, mrd, mrdd) = resultant(m, inertia, g, pose_d, wrench_d)
    np.testing.assert_allclose(f, m * (pose_d[2][:, :2] - g) - wrench_d[0][:, :2], atol=1e-12)
    np.testing.assert_allclose(mr, inertia * pose_d[2][:, 2] - wrench_d[0][:, 2], atol=1e-12)
    inner = slice(2, -2)
    for value, rate in ((f, fd), (fd, fdd), (mr, mrd), (mrd, mrdd)):
        np.testing.assert_allclose(np.gradient(value, dt, axis=0)[inner], rate[inner],
                                   rtol=1e-4, atol=1e-4 * np.abs(rate).max())


# ----------------------------------------------------------------------------- more closed form


def _cradle(tilt, mu, fcc, load=(0.0, 4.2), swap=False):
    """Two palms on a disc of radius 0.1, normals tilted up by ``tilt``; optionally swapped."""
    tilt = np.atleast_1d(tilt)
    n1 = np.stack([np.cos(tilt), np.sin(tilt)], axis=1)
    n2 = np.stack([-np.cos(tilt), np.sin(tilt)], axis=1)
    normals = np.stack([n2, n1] if swap else [n1, n2], axis=1)
    N = len(tilt)
    return build_problem(-0.1 * normals, normals, np.broadcast_to(mu, (N, 2)),
                         np.broadcast_to(load, (N, 2)), np.zeros((N, 1)),
                         critical_force=None if fcc is None else np.full(N, fcc))


@pytest.mark.parametrize("swap", [False, True])
@pytest.mark.parametrize("fcc", [None, 2.0])
def test_closed_form_feasibility_edge_agrees_with_quadprog(swap, fcc):
    """Sweep mu through the feasibility threshold of a cradle, both contact orders: the closed
    form's interval test (lo <= hi) and its forces agree with an active-set QP sample by sample."""
    tilt = np.full(41, -0.3)  # palms above the equator: friction holds the weight up
    mu = np.linspace(0.1, 0.8, 41)
    prob = _cradle(tilt, mu[:, None] * np.ones(2), fcc, load=(0.8, 4.2), swap=swap)
    cf = get_backend("closed-form").solve(prob)
    qp = get_backend("qpsolvers:quadprog").solve(prob)
    np.testing.assert_array_equal(cf.infeasible(), qp.infeasible())
    assert 3 <= cf.infeasible().sum() <= 38  # the threshold lies inside the sweep
    ok = ~cf.infeasible()
    np.testing.assert_allclose(cf.x[ok], qp.x[ok], atol=1e-7)
    assert set(cf.status[ok]) == {"optimal"}


@pytest.mark.parametrize("gap", [1e-3, 1e-6])
def test_closed_form_calls_a_small_infeasibility_gap_infeasible(gap):
    """Palms under a disc (normals 0.9 rad above horizontal, outside each other's cone of
    mu = 0.5, so Eq. (17) fails and the squeeze window is bounded) pushed sideways until the
    window of the null-space coordinate closes: just past it, lo - hi = ``gap`` [N]. The
    closed form must say infeasible there, as quadprog does; its round-off allowance (1e-12)
    is no licence to pass small gaps as feasible."""
    def problem(fx):
        return _cradle(np.array([0.9]), 0.5, None, load=(fx, 4.2))

    def interval_gap(fx):
        lo, hi = get_backend("closed-form").solve(problem(fx)).extras["lambda_interval"]
        return float(lo[0] - hi[0])

    a, b = 0.0, 6.0  # feasible at a, infeasible at b; the gap grows linearly with fx
    assert interval_gap(a) < 0 < interval_gap(b)
    for _ in range(200):  # bisect on the lateral load for lo - hi = gap
        m = 0.5 * (a + b)
        a, b = (a, m) if interval_gap(m) > gap else (m, b)
    fx = b
    assert gap <= interval_gap(fx) < 1.01 * gap
    assert get_backend("closed-form").solve(problem(fx)).infeasible().all()
    assert get_backend("qpsolvers:quadprog").solve(problem(fx)).infeasible().all()
    ok = problem(a - 1e-3)  # and just inside, both find forces
    assert not get_backend("closed-form").solve(ok).infeasible().any()


@pytest.mark.parametrize("swap", [False, True])
def test_closed_form_without_a_set_point_is_the_minimum_norm_split(swap):
    """No f_cc^d and wide cones: lambda = 0, the forces are A^+ w (KKT with no active row)."""
    prob = _cradle(np.array([0.3, 0.6]), 20.0, None, load=(0.5, 4.2), swap=swap)
    sol = get_backend("closed-form").solve(prob)
    for i in range(2):
        f_m = np.linalg.pinv(prob.A[i]) @ prob.b[i]
        np.testing.assert_allclose(sol.x[i], f_m, atol=1e-12)
        assert np.all(prob.G[i] @ sol.x[i] - prob.h[i] < 0)  # no row active


def test_a_flat_infeasible_row_spoils_only_its_own_sample():
    base = _cradle(np.array([0.3, 0.3]), 1.5, None)
    G = np.concatenate([base.G, np.zeros((2, 1, 4))], axis=1)
    h = np.concatenate([base.h, np.array([[-1.0], [0.0]])], axis=1)  # 0 <= -1 for sample 0 only
    prob = ForceProblem(base.A, base.b, G, h, base.C, base.c, base.row_labels + [(0, "flat")],
                        [], 2, 2, "linear-exact")
    sol = get_backend("closed-form").solve(prob)
    assert sol.status.tolist() == ["infeasible", "optimal"]


def test_a_cone_infeasible_sample_next_to_an_inconsistent_one_stays_infeasible():
    """3D pair (the closed form applies after the moment row about e12 is dropped)."""
    pts = np.array([[[-0.1, 0, 0], [0.1, 0, 0]]] * 3)
    nrm = np.array([[[1.0, 0, 0], [-1.0, 0, 0]]] * 2 + [[[1.0, 0, 0], [1.0, 0, 0]]])
    force = np.array([[0, 0, 2.0]] * 3)  # sample 2: palm 2 faces away, cannot squeeze
    moment = np.array([[0.0, 0, 0], [0.3, 0, 0], [0.0, 0, 0]])
    prob = build_problem(pts, nrm, np.full(2, 0.5), force, moment,
                         critical_force=np.full(3, 5.0), cone="pyramid")
    sol = get_backend("closed-form").solve(prob)
    assert sol.status.tolist() == ["optimal", "infeasible", "infeasible"]


def test_residuals_measure_the_second_order_cone_violation():
    pts = np.array([[[-0.1, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]])
    nrm = -pts / 0.1
    prob = build_problem(pts, nrm, np.full(3, 0.5), np.zeros((1, 3)), np.zeros((1, 3)))
    f = np.zeros((1, 3, 3))
    f[0, 0] = [1.0, 0.0, 2.0]  # f.n = 1, |f_t| = 2: outside mu = 0.5 by 2 - 0.5 = 1.5
    _, viol = residuals(prob, f.reshape(1, -1))
    assert viol[0] == pytest.approx(1.5, abs=1e-12)


def test_allocation_moment_reference_point_moves_the_moment_not_the_forces():
    """The same wrench, its moment taken about another point (m' = m - (p - 0) x f_r)."""
    req = {
        "contacts": [
            {"point": [-0.1, 0.0], "normal": [1.0, 0.0], "friction_coefficient": 0.9},
            {"point": [0.1, 0.0], "normal": [-1.0, 0.0], "friction_coefficient": 0.9},
        ],
        "force": [0.4, 3.0], "moment": 0.02, "critical_force": 1.0,
    }
    p = np.array([0.05, 0.2])
    shifted = {**req, "reference_point": p.tolist(),
               "moment": 0.02 - (p[0] * 3.0 - p[1] * 0.4)}
    a, b = planner.allocate(req), planner.allocate(shifted)
    np.testing.assert_allclose(a.forces, b.forces, atol=1e-12)


def test_allocation_min_normal_force_binds_on_the_light_palm():
    req = {
        "contacts": [
            {"point": [-0.1, 0.0], "normal": [1.0, 0.0], "friction_coefficient": 5.0},
            {"point": [0.1, 0.0], "normal": [-1.0, 0.0], "friction_coefficient": 5.0},
        ],
        "force": [3.0, 0.0], "moment": 0.0, "min_normal_force": 1.0,
    }
    res = planner.allocate(req)
    assert min(res.normal_forces) == pytest.approx(1.0, abs=1e-9)
    assert max(res.normal_forces) == pytest.approx(4.0, abs=1e-9)
    assert planner.allocate({**req, "backend_options": {"cone_facets": 4}},
                            backend="qpsolvers:quadprog").normal_forces == pytest.approx(
                                res.normal_forces, abs=1e-9)


def test_residuals_are_per_sample_and_name_the_critical_shortfall():
    """Two samples, different violations: each gets its own; a squeeze 0.35 N short of the
    active critical bound (Eqs. (33)-(34)) is a violation of exactly 0.35 N."""
    prob = _cradle(np.array([0.2, 0.2]), 2.0, 3.0)
    x = get_backend("closed-form").solve(prob).x
    e12 = np.array([1.0, 0.0])
    short = x.copy()
    short[1] -= 0.35 * np.r_[e12, -e12]  # squeeze both palms 0.35 N less
    bal, viol = residuals(prob, short)
    assert viol[0] <= 1e-12 and viol[1] == pytest.approx(0.35, abs=1e-9)
    assert np.all(bal <= 1e-12)  # the squeeze is internal: balance still holds, Eq. (18)
    pts = np.array([[[-0.1, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]] * 2)
    soc = build_problem(pts, -pts / 0.1, np.full(3, 0.5), np.zeros((2, 3)), np.zeros((2, 3)))
    f = np.zeros((2, 3, 3))
    f[:, :, :] = -pts / 0.1  # unit normal pushes: inside every cone
    f[1, 0] = [1.0, 0.0, 2.0]  # sample 1, contact 0: |f_t| = 2 > 0.5 f.n = 0.5
    _, viol = residuals(soc, f.reshape(2, -1))
    assert viol[0] == 0.0 and viol[1] == pytest.approx(1.5, abs=1e-12)


def test_coincident_spatial_contacts_are_degenerate_in_a_reduced_batch():
    """A 3D pair batch (rank 5 by structure) with one sample whose contacts coincide (rank 3)."""
    pts = np.array([[[-0.1, 0, 0], [0.1, 0, 0]], [[0.1, 0, 0], [0.1, 0, 0]]])
    nrm = np.array([[[1.0, 0, 0], [-1.0, 0, 0]], [[-1.0, 0, 0], [-1.0, 0, 0]]])
    prob = build_problem(pts, nrm, np.full(2, 0.5), np.array([[0, 0, 2.0]] * 2),
                         np.zeros((2, 3)), cone="pyramid")
    assert prob.A.shape[1] == 5
    assert prob.degenerate is not None and prob.degenerate.tolist() == [False, True]
    sol = get_backend("qpsolvers:quadprog").solve(prob)
    assert sol.status.tolist() == ["optimal", "infeasible"]


def test_planar_allocations_report_the_exact_cone():
    res = planner.allocate({
        "contacts": [{"point": [-0.1, 0.0], "normal": [1.0, 0.0]},
                     {"point": [0.1, 0.0], "normal": [-1.0, 0.0]}],
        "force": [0.0, 3.0], "moment": 0.0, "critical_force": 4.0})
    assert res.friction_model == "linear-exact" and res.friction_conservatism == 0.0
