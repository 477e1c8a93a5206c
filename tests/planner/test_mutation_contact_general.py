"""Contacts on a general shape (planner/contact_general.py): rates, phi_O derivative, split.

Written against the mutants that survived `make mutate`: each check is an independent
formulation (finite differences, the balance laws, the circle as a special case).
Round 2 (issue 8 item 7): roots of Eqs. (31)-(33) built by hand (choose the contacts and
the forces, compute the load they balance), so Newton's verdict is known exactly; the
fallback's objective is scale-free; continuation along a turning thin ellipse.
"""

import numpy as np
import pytest
from planner_helpers import assert_continued, converges_from_circle_guess

from planner import contact_general as cg
from planner.grasp import critical_force, e12, resultant
from planner.shapes import Circle, Ellipse

ELLIPSE = Ellipse(0.14, 0.08)
MASS = 0.43
INERTIA = MASS * (0.14**2 + 0.08**2) / 4


def _rotating_plan(t: np.ndarray):
    """Ellipse turning as phi_O = 0.3 sin(pi t) while x_O = 0.05 sin(2 pi t): analytic inputs."""
    n, w = len(t), np.pi
    pose = [np.zeros((n, 3)) for _ in range(5)]
    for k in range(5):
        pose[k][:, 2] = 0.3 * w**k * np.sin(w * t + k * np.pi / 2)
        pose[k][:, 0] = 0.05 * (2 * w) ** k * np.sin(2 * w * t + k * np.pi / 2)
    wrench = [np.zeros((n, 3)) for _ in range(3)]
    f_r, m_r = resultant(MASS, INERTIA, np.array([0.0, -9.81]), pose, wrench)
    f_cc = (np.full(n, 10.0), np.zeros(n), np.zeros(n))
    phi_o = tuple(pose[k][:, 2] for k in range(3))
    return cg.general_shape(ELLIPSE, f_r, m_r, f_cc, phi_o, t), phi_o[0]


def _critical(plan, phi_o):
    n1, r1, *_ = cg.contact_geometry(ELLIPSE, plan.phi1, phi_o)
    n2, r2, *_ = cg.contact_geometry(ELLIPSE, plan.phi2, phi_o)
    e = (r2 - r1) / np.linalg.norm(r2 - r1, axis=1)[:, None]
    a1 = plan.force1 * np.einsum("ij,ij->i", n1, e)
    a2 = -plan.force2 * np.einsum("ij,ij->i", n2, e)
    return (a2 < a1).astype(int)


@pytest.fixture(scope="module")
def rotating():
    t = np.arange(0.15, 0.35, 1e-3)
    plan, phi_o = _rotating_plan(t)
    return t, plan, phi_o


def test_rates_of_a_rotating_ellipse_match_finite_differences_of_the_plan(rotating):
    """phi rates to O(dt^2) (1.5e-5 rad/s^2 at dt = 1 ms); the nested numerical phi_O
    derivative this replaced left the accelerations 2.3e-3 rad/s^2 off at any dt."""
    t, plan, phi_o = rotating
    assert plan.exact.all()
    crit = _critical(plan, phi_o)
    switch = np.flatnonzero(np.diff(crit))
    assert len(switch) == 1  # f_r's tilt changes side once in this window
    keep = np.ones(len(t), dtype=bool)
    keep[[0, -1]] = False
    keep[switch[0] - 1:switch[0] + 3] = False
    for i in (1, 2):
        phi, rate, accel = (getattr(plan, f"phi{i}{s}") for s in ("", "_dot", "_ddot"))
        assert np.abs(rate - np.gradient(phi, t))[keep].max() < 1e-5
        assert np.abs(accel - np.gradient(rate, t))[keep].max() < 1e-4
        assert np.abs(accel).max() > 1.0  # not a vacuous comparison


def test_the_rate_jumps_where_the_critical_contact_changes(rotating):
    """Eq. (19)'s min has a kink: at the switch the planned rate is one-sided, and the
    one-sided differences on each side match the planned rates there (a real jump of
    about 0.1 rad/s, not an error of the rates)."""
    t, plan, phi_o = rotating
    s = int(np.flatnonzero(np.diff(_critical(plan, phi_o)))[0])
    for i in (1, 2):
        phi, rate = getattr(plan, f"phi{i}"), getattr(plan, f"phi{i}_dot")
        left = (phi[s] - phi[s - 1]) / (t[s] - t[s - 1])
        right = (phi[s + 2] - phi[s + 1]) / (t[s + 2] - t[s + 1])
        assert abs(left - 0.5 * (rate[s] + rate[s - 1])) < 1e-5
        assert abs(right - 0.5 * (rate[s + 2] + rate[s + 1])) < 1e-5
        assert abs(right - left) > 1e-2


@pytest.mark.parametrize("critical", [0, 1])
def test_phi_o_derivative_of_the_residual_matches_finite_differences(critical):
    rng = np.random.default_rng(7)
    n = 12
    z = np.column_stack([rng.uniform(-0.5, 0.5, n), np.pi + rng.uniform(-0.5, 0.5, n),
                         rng.uniform(5, 15, n), rng.uniform(5, 15, n)])
    fr, mr, fc = rng.normal(size=(n, 2)), rng.normal(size=n), rng.uniform(1, 5, n)
    po = rng.normal(size=n)
    crit = np.full(n, critical)
    exact = cg.residual_phi_o_rate(ELLIPSE, z, po, crit)
    h = 1e-6
    rp, _ = cg.residual_and_jacobian(ELLIPSE, z, fr, mr, fc, po + h, crit)
    rm, _ = cg.residual_and_jacobian(ELLIPSE, z, fr, mr, fc, po - h, crit)
    np.testing.assert_allclose(exact, (rp - rm) / (2 * h), atol=1e-6, rtol=1e-6)
    assert np.abs(exact[:, 2:]).min() > 1e-3  # both rows really depend on phi_O
    # a disc does not care how it is turned
    assert np.abs(cg.residual_phi_o_rate(Circle(0.11), z, po, crit)).max() < 1e-12


def test_split_balances_the_load_with_the_critical_force_at_its_set_point():
    """The closed-form split at arbitrary contacts: Eqs. (29)-(30) about r_O and Eq. (19)."""
    rng = np.random.default_rng(11)
    k = 40
    phi1, phi2 = rng.uniform(-0.4, 0.4, k), np.pi + rng.uniform(-0.4, 0.4, k)
    fr = np.column_stack([rng.normal(size=k), 3 + rng.uniform(size=k)])
    mr, fc, po = 0.05 * rng.normal(size=k), rng.uniform(2, 10, k), 0.3 * rng.normal(size=k)
    f1, f2, e = cg._split(ELLIPSE, phi1, phi2, fr, mr, fc, po)
    _, rho1, *_ = cg.contact_geometry(ELLIPSE, phi1, po)
    _, rho2, *_ = cg.contact_geometry(ELLIPSE, phi2, po)
    ok = np.isfinite(f1).all(axis=1)
    assert ok.sum() > k // 2
    np.testing.assert_allclose((f1 + f2)[ok], fr[ok], atol=1e-9)
    moment = (rho1[:, 0] * f1[:, 1] - rho1[:, 1] * f1[:, 0]
              + rho2[:, 0] * f2[:, 1] - rho2[:, 1] * f2[:, 0])
    np.testing.assert_allclose(moment[ok], mr[ok], atol=1e-9)
    np.testing.assert_allclose(critical_force(f1, f2, e)[ok], fc[ok], atol=1e-9)
    d = rho2 - rho1
    np.testing.assert_allclose(e, d / np.linalg.norm(d, axis=1)[:, None], atol=1e-15)


@pytest.mark.parametrize("case", ["root-in-box", "box-binds"])
def test_minimax_contacts_reach_the_minimax_of_the_friction_angles(case):
    """The fallback's answer: zero friction where (31)-(34) have a root in the box; else on the
    valley |alpha_1| = |alpha_2| (at the box edge here), below every point of a fine grid."""
    from planner.contact_circle import circle_closed_form
    from planner.grasp import friction_angles
    from planner.plane import unit

    shape, fr, m_r, po = {"root-in-box": (Ellipse(0.12, 0.10), np.array([0.0, 4.2]), 0.05, 0.0),
                          "box-binds": (Ellipse(0.14, 0.09), np.array([1.0, 4.2]), -0.08, 0.3)}[case]
    z3 = np.zeros((1, 2))
    g = circle_closed_form((fr[None], z3, z3), (np.array([10.0]), np.zeros(1), np.zeros(1)))
    z0 = np.array([g.phi1[0], g.phi2[0]])
    p = cg.minimax_contacts(shape, z0, fr, m_r, 10.0, po)
    assert np.all(np.abs(p - z0) <= cg.MINIMAX_BOX + 1e-12)
    f1, f2, _ = cg._split(shape, p[:1], p[1:], fr[None], np.array([m_r]), np.array([10.0]),
                          np.array([po]))
    a1, a2 = friction_angles(f1, unit(p[:1]))[0], friction_angles(f2, unit(p[1:]))[0]
    best = cg._minimax_objective(shape, p[None], fr, m_r, 10.0, po)[0]
    assert best == pytest.approx(max(abs(a1), abs(a2)), abs=1e-15)
    o = np.linspace(-cg.MINIMAX_BOX, cg.MINIMAX_BOX, 101)
    grid = np.stack(np.meshgrid(o, o, indexing="ij"), axis=-1).reshape(-1, 2) + z0
    finest = cg._minimax_objective(shape, grid, fr, m_r, 10.0, po).min()
    assert best < finest - 1e-5  # the SLSQP polish goes below any grid point
    if case == "root-in-box":
        assert best < 1e-12
    else:
        assert abs(abs(a1) - abs(a2)) < 1e-9 and best > 0.1
        assert np.isclose(np.abs(p - z0).max(), cg.MINIMAX_BOX, atol=1e-9)


def _root(phi1, phi2, F1, F2, phi_o, critical):
    """(f_r, m_r, f_cc) for which z = (phi1, phi2, F1, F2) solves Eqs. (31)-(33) exactly."""
    n1, rho1, _, psi1 = cg.contact_geometry(ELLIPSE, phi1, phi_o)
    n2, rho2, _, psi2 = cg.contact_geometry(ELLIPSE, phi2, phi_o)
    f_r = F1[:, None] * n1 + F2[:, None] * n2  # Eq. (31)
    m_r = F1 * ELLIPSE.h(psi1, 1) + F2 * ELLIPSE.h(psi2, 1)  # Eq. (32)
    e = e12(rho1, rho2)
    f_cc = np.where(critical == 1, -F2 * np.einsum("ij,ij->i", n2, e),
                    F1 * np.einsum("ij,ij->i", n1, e))  # Eq. (33)
    return f_r, m_r, f_cc


def test_newton_accepts_a_root_only_with_both_contacts_pushing():
    phi1 = np.array([0.1, 0.1, 0.05, -0.1])
    phi2 = np.array([np.pi - 0.2, np.pi - 0.2, np.pi + 0.1, np.pi])
    F1 = np.array([6.0, -3.0, 0.4, 5.0])  # a pulling contact 1 in sample 1; 0.4 N in sample 2
    F2 = np.array([5.0, 5.0, 0.3, -2.0])
    phi_o, crit = np.array([0.0, 0.2, -0.3, 0.1]), np.array([0, 0, 1, 0])
    f_r, m_r, f_cc = _root(phi1, phi2, F1, F2, phi_o, crit)
    z0 = np.column_stack([phi1, phi2, F1, F2])
    r, _ = cg.residual_and_jacobian(ELLIPSE, z0, f_r, m_r, f_cc, phi_o, crit)
    assert np.abs(r).max() < 1e-14  # roots by construction
    z, ok = cg._newton(ELLIPSE, z0, f_r, m_r, f_cc, phi_o, crit)
    np.testing.assert_array_equal(z, z0)  # nothing to do at a root
    assert ok.tolist() == [True, False, True, False]


def test_minimax_objective_is_scale_free():
    """max(|alpha_1|, |alpha_2|) of the split at candidate contacts is unchanged when f_r,
    m_r and f_cc^d are all scaled by 1e-3 (normal forces well below 1 N): friction angles
    do not depend on the size of the load. (The split's cones, mu = 1e3, already keep
    every normal force positive, so the objective's own positivity test never binds.)"""
    o = np.linspace(-0.6, 0.6, 13)
    P = np.stack(np.meshgrid(o, np.pi + o, indexing="ij"), axis=-1).reshape(-1, 2)
    fr, mr, fc, po = np.array([0.8, 4.0]), 0.03, 6.0, 0.2
    big = cg._minimax_objective(ELLIPSE, P, fr, mr, fc, po)
    small = cg._minimax_objective(ELLIPSE, P, 1e-3 * fr, 1e-3 * mr, 1e-3 * fc, po)
    assert np.isfinite(big).all() and big.max() > 0.1
    np.testing.assert_allclose(small, big, rtol=1e-9)
    f1, f2, _ = cg._split(ELLIPSE, P[:, 0], P[:, 1], np.tile(1e-3 * fr, (len(P), 1)),
                          np.full(len(P), 1e-3 * mr), np.full(len(P), 1e-3 * fc),
                          np.full(len(P), po))
    assert np.abs(np.r_[f1, f2]).max() < 0.1  # the small case really is small


def _turning(mr_val, n=9):
    """A thin ellipse turned from 0 to 1.6 rad under a constant load (static inputs)."""
    po = np.linspace(0.0, 1.6, n)
    z = np.zeros(n)
    fr = np.column_stack([z, np.full(n, 4.2)])
    return (fr, 0 * fr, 0 * fr), (np.full(n, mr_val), z, z), (np.full(n, 10.0), z, z), (po, z, z)


THIN = Ellipse(0.14, 0.06)


def test_continuation_takes_the_root_next_to_the_converged_neighbour():
    """At phi_O = 1.0 rad Newton from the circle guess misses the root; it is then continued
    from the converged sample before it (a trajectory stays on one branch)."""
    f_r, m_r, f_cc, phi_o = _turning(0.05)
    assert converges_from_circle_guess(THIN, f_r, m_r, f_cc, phi_o) == [True] * 5 + [False] + [
        True] * 3
    plan = cg.general_shape(THIN, f_r, m_r, f_cc, phi_o, np.arange(9) * 0.01)
    assert plan.exact.all()
    assert_continued(THIN, plan, f_r, m_r, f_cc, phi_o, i=5, j=4)


def _disc_split_angle(R, phi1, phi2, fr, mr, fc):
    """max(|alpha_1|, |alpha_2|) of the squeezed split on a disc, by SVD (not the planner's split).

    Contacts at -R n_i (n_i = (cos phi_i, sin phi_i)), balance f_1 + f_2 = f_r and
    rho_1 x f_1 + rho_2 x f_2 = m_r: the minimum-norm forces (pseudo-inverse) plus the
    squeeze lambda (e12, -e12) / sqrt(2) that brings min(f_1.e12, -f_2.e12) to f_cc^d
    (Eqs. (19), (33)-(34)); inf where lambda < 0 (the split already squeezes harder) or a
    palm would pull. Vectorised over the contact pairs phi1, phi2 (K,).
    """
    n1 = np.stack([np.cos(phi1), np.sin(phi1)], axis=-1)
    n2 = np.stack([np.cos(phi2), np.sin(phi2)], axis=-1)
    r1, r2 = -R * n1, -R * n2
    A = np.zeros((len(phi1), 3, 4))
    A[:, 0, [0, 2]] = 1.0
    A[:, 1, [1, 3]] = 1.0
    A[:, 2, :] = np.column_stack([-r1[:, 1], r1[:, 0], -r2[:, 1], r2[:, 0]])
    f = np.einsum("kij,j->ki", np.linalg.pinv(A), np.r_[fr, mr])
    e = (r2 - r1) / np.linalg.norm(r2 - r1, axis=1)[:, None]
    s1 = np.einsum("ki,ki->k", f[:, :2], e)
    s2 = -np.einsum("ki,ki->k", f[:, 2:], e)
    lam = np.sqrt(2.0) * (fc - np.minimum(s1, s2))
    f1 = f[:, :2] + lam[:, None] * e / np.sqrt(2.0)
    f2 = f[:, 2:] - lam[:, None] * e / np.sqrt(2.0)
    a = [np.abs(np.arctan2(n[:, 0] * g[:, 1] - n[:, 1] * g[:, 0], np.einsum("ki,ki->k", n, g)))
         for n, g in ((n1, f1), (n2, f2))]
    push = (np.einsum("ki,ki->k", n1, f1) > 0) & (np.einsum("ki,ki->k", n2, f2) > 0)
    return np.where((lam >= 0) & push, np.maximum(*a), np.inf)


def test_no_root_sample_takes_the_minimax_contacts_and_differenced_rates():
    """general_shape where Eqs. (31)-(34) have no root (m_r != 0 on a disc: Eq. (32) reads
    -m_r = 0), cheaply: the disc's Eq. (32) row of the Jacobian is zero, so every Newton
    start stops at once. The middle of three samples is such a sample. Its contacts are the
    bounded minimax (by an SVD split and a grid, not the planner's split), its forces NaN,
    and its rates the second-order differences of the planned angles (by hand)."""
    R, t = 0.1, np.array([0.0, 0.1, 0.2])
    z3 = np.zeros(3)
    fr = np.column_stack([0.3 * np.sin(t), 4.0 + t**2])
    frd = np.column_stack([0.3 * np.cos(t), 2 * t])
    frdd = np.column_stack([-0.3 * np.sin(t), 2 + z3])
    mr, fc, po = np.array([0.0, 0.02, 0.0]), np.full(3, 2.0), 0.2 * t
    plan = cg.general_shape(Circle(R), (fr, frd, frdd), (mr, z3, z3), (fc, z3, z3),
                            (po, 0.2 + z3, z3), t)
    assert plan.exact.tolist() == [True, False, True]
    assert np.isnan([plan.force1[1], plan.force2[1]]).all()
    assert np.isfinite(np.r_[plan.force1[[0, 2]], plan.force2[[0, 2]]]).all()
    # the moment-free plan of Figure 6 at sample 1, by hand: f_i = f_r / 2 +- f_cc R(-90) e_r
    u = np.array([fr[1, 1], -fr[1, 0]]) / np.linalg.norm(fr[1])
    z0 = [np.arctan2(*(0.5 * fr[1] + s * fc[1] * u)[::-1]) for s in (1.0, -1.0)]
    p = np.array([plan.phi1[1], plan.phi2[1]])
    p = z0 + (p - z0 + np.pi) % (2 * np.pi) - np.pi  # the plan's branch, not its value
    assert np.abs(p - z0).max() <= cg.MINIMAX_BOX + 1e-12
    at_plan = _disc_split_angle(R, p[:1], p[1:], fr[1], mr[1], fc[1])[0]
    at_guess = _disc_split_angle(R, np.array(z0[:1]), np.array(z0[1:]), fr[1], mr[1], fc[1])[0]
    o = np.linspace(-cg.MINIMAX_BOX, cg.MINIMAX_BOX, 41)
    g1, g2 = (a.ravel() for a in np.meshgrid(z0[0] + o, z0[1] + o, indexing="ij"))
    grid_best = _disc_split_angle(R, g1, g2, fr[1], mr[1], fc[1]).min()
    assert np.isfinite(grid_best) and at_plan < at_guess - 1e-3  # the fallback helps
    assert at_plan <= grid_best + 1e-9
    dt = t[1] - t[0]
    for ph, rate, acc in ((plan.phi1, plan.phi1_dot, plan.phi1_ddot),
                          (plan.phi2, plan.phi2_dot, plan.phi2_ddot)):
        # np.gradient(edge_order=2) on three points is the interpolating parabola's slope
        assert rate[1] == pytest.approx((ph[2] - ph[0]) / (2 * dt), rel=1e-9)
        assert acc[1] == pytest.approx((ph[0] - 2 * ph[1] + ph[2]) / dt**2, rel=1e-9)
        assert abs(acc[1]) > 1.0  # the differenced jump, not a zero left in place
