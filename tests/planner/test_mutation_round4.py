"""Mutation testing, round 4 (issue 8 item 7): contact_general's paths that no test reached.

Every mutant of planner/contact_general.py was run (docs/mutation.md, round 4); these tests
kill the 42 that changed a plan. Roots of Eqs. (31)-(33) are built by hand (choose contacts
and forces, compute the load they balance), so the planner's answer is known exactly:
- the multi-start: a tilted ellipse where Newton from the circle guess finds only roots that
  break Eq. (34), checked against Eqs. (31)-(34) written with cross products (not h');
- continuation backwards, the minimax finding no feasible split, general_shape's default
  t=None, tolerances relative to each sample's load, a load that is mostly a moment, and the
  minimax fallback's box on both sides (mirror images) under warnings-as-errors.
"""

import numpy as np
import pytest
from planner_helpers import assert_continued, converges_from_circle_guess

from planner import contact_general as cg
from planner.contact_circle import circle_closed_form
from planner.shapes import Ellipse


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _contacts(shape, phi, phi_o):
    """Inward normal n = (cos phi, sin phi) and contact offset rho = R(phi_O) b(psi), by hand."""
    psi = phi - phi_o + np.pi  # the outward body-frame normal is opposite the palm's
    c, s = np.cos(phi_o), np.sin(phi_o)
    b = shape.boundary(psi)
    rho = np.stack([c * b[..., 0] - s * b[..., 1], s * b[..., 0] + c * b[..., 1]], axis=-1)
    return np.stack([np.cos(phi), np.sin(phi)], axis=-1), rho


def _load(shape, phi1, phi2, F1, F2, phi_o, critical):
    """(f_r, m_r, f_cc^d) that z = (phi1, phi2, F1, F2) balances exactly, Eqs. (31)-(33)."""
    (n1, r1), (n2, r2) = _contacts(shape, phi1, phi_o), _contacts(shape, phi2, phi_o)
    f1, f2 = F1 * n1, F2 * n2
    e = (r2 - r1) / np.linalg.norm(r2 - r1)
    f_cc = -f2 @ e if critical == 1 else f1 @ e
    return f1 + f2, _cross(r1, f1) + _cross(r2, f2), f_cc


def test_multi_start_finds_the_root_the_circle_guess_misses_eqs_31_34():
    """A single sample (so no continuation): ellipse 0.11 x 0.07 m turned by 1.5 rad, palm 2
    critical, the root (phi_1, phi_2) = (0, pi - 0.7) rad with |f_1| = 9 N, |f_2| = 6 N. From
    the circle guess (0.6 rad from phi_2) Newton converges with either contact designated
    critical, but both roots violate Eq. (34): only the multi-start finds the exact plan."""
    shape, phi_o, crit = Ellipse(0.11, 0.07), 1.5, 1
    root = np.array([0.0, np.pi - 0.7, 9.0, 6.0])
    f_r, m_r, f_cc = _load(shape, *root, phi_o, crit)
    z1, f_r1 = np.zeros(1), f_r[None]
    guess = circle_closed_form((f_r1, 0 * f_r1, 0 * f_r1), (np.array([f_cc]), z1, z1))
    z0 = np.column_stack([guess.phi1, guess.phi2, guess.force1, guess.force2])
    assert np.abs(z0[0, 1] - root[1]) > 0.5  # the root is far from the guess
    args = (f_r1, np.array([m_r]), np.array([f_cc]), np.array([phi_o]))
    for c in (0, 1):  # Newton from the guess: a root of (31)-(33) that breaks (34)
        z, conv = cg._newton(shape, z0, *args, np.array([c]))
        assert conv[0] and not cg._other_holds(shape, z, args[2], args[3], np.array([c]))[0]
    assert not cg._solve_exact(shape, z0, *args)[1][0]

    plan = cg.general_shape(shape, (f_r1, 0 * f_r1, 0 * f_r1), (args[1], z1, z1),
                            (args[2], z1, z1), (args[3], z1, z1))
    assert plan.exact.tolist() == [True]
    got = np.array([plan.phi1[0], plan.phi2[0], plan.force1[0], plan.force2[0]])
    got[:2] = root[:2] + (got[:2] - root[:2] + np.pi) % (2 * np.pi) - np.pi  # same branch
    np.testing.assert_allclose(got, root, atol=1e-9)
    (n1, r1), (n2, r2) = (_contacts(shape, p, phi_o) for p in (plan.phi1[0], plan.phi2[0]))
    f1, f2 = plan.force1[0] * n1, plan.force2[0] * n2
    e = (r2 - r1) / np.linalg.norm(r2 - r1)
    scale = np.linalg.norm(f_r) + f_cc
    assert np.linalg.norm(f1 + f2 - f_r) < 1e-10 * scale  # Eq. (31)
    assert abs(_cross(r1, f1) + _cross(r2, f2) - m_r) < 1e-10 * scale * shape.mean_radius  # Eq. (32)
    assert -f2 @ e == pytest.approx(f_cc, abs=1e-10 * scale)  # Eq. (33), palm 2 critical
    assert f1 @ e > f_cc + 1.0  # Eq. (34) with room: the other palm squeezes harder
    assert plan.force1[0] > 0 and plan.force2[0] > 0  # Eq. (15): both palms push


def test_exact_rates_need_no_sample_times_and_match_differences_of_the_plan():
    """general_shape's default t=None: at exact samples the rates come from the implicit-function
    theorem on Eqs. (31)-(33), not from the sampling, so they are the same as with t given and
    match the central differences of the planned angles (to 2e-8 rad/s and 7e-9 rad/s^2 at
    dt = 1 ms: a smooth load on an ellipse turning at 0.3 rad/s)."""
    shape, t = Ellipse(0.12, 0.09), np.array([0.0, 1e-3, 2e-3])
    z = np.zeros(3)
    f_r = (np.column_stack([0.5 + 0.2 * t, 4.2 - t**2]), np.column_stack([0.2 + z, -2 * t]),
           np.column_stack([z, -2.0 + z]))
    m_r, f_cc, phi_o = (0.03 + 0.01 * t, 0.01 + z, z), (8.0 + z, z, z), (0.3 * t, 0.3 + z, z)
    plan = cg.general_shape(shape, f_r, m_r, f_cc, phi_o)
    timed = cg.general_shape(shape, f_r, m_r, f_cc, phi_o, t)
    assert plan.exact.all()
    for name in ("phi1", "phi2", "phi1_dot", "phi2_dot", "phi1_ddot", "phi2_ddot"):
        np.testing.assert_array_equal(getattr(plan, name), getattr(timed, name))
    dt = t[1]
    for phi, rate, acc in ((plan.phi1, plan.phi1_dot, plan.phi1_ddot),
                           (plan.phi2, plan.phi2_dot, plan.phi2_ddot)):
        assert rate[1] == pytest.approx((phi[2] - phi[0]) / (2 * dt), abs=1e-7)
        assert acc[1] == pytest.approx((phi[0] - 2 * phi[1] + phi[2]) / dt**2, abs=1e-6)
        assert abs(rate[1]) > 0.1 and abs(acc[1]) > 0.1  # the contacts do roll, unevenly


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_minimax_fallback_warns_of_nothing_on_a_disc_with_a_moment(side):
    """The bounded minimax on a disc with m_r = +-0.02 N m (no root of Eqs. (31)-(34)): quiet
    under warnings-as-errors (SLSQP's options spelt as scipy reads them, a grid that never
    divides by zero), both friction angles equal at the optimum, and palm 2 held at the box's
    upper edge, or in the mirror image (m_r and f_r.x reversed, phi -> pi - phi swaps the
    palms) palm 1 at its lower edge."""
    import warnings

    from planner.grasp import friction_angles
    from planner.plane import unit
    from planner.shapes import Circle

    shape, fr, m_r, f_cc = Circle(0.1), np.array([0.3 * side, 4.0]), 0.02 * side, 2.0
    z2 = np.zeros((1, 2))
    g = circle_closed_form((fr[None], z2, z2), (np.array([f_cc]), np.zeros(1), np.zeros(1)))
    z0 = np.array([g.phi1[0], g.phi2[0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = cg.minimax_contacts(shape, z0, fr, m_r, f_cc, 0.0)
    d = p - z0 if side > 0 else -(p - z0)[::-1]  # the mirror swaps the palms' roles
    assert d[1] == pytest.approx(cg.MINIMAX_BOX, abs=1e-9) and 0.03 < d[0] < 0.04
    f1, f2, _ = cg._split(shape, p[:1], p[1:], fr[None], np.array([m_r]), np.array([f_cc]),
                          np.zeros(1))
    a1, a2 = friction_angles(f1, unit(p[:1]))[0], friction_angles(f2, unit(p[1:]))[0]
    assert abs(abs(a1) - abs(a2)) < 1e-9 and abs(a1) > 1e-3


def test_a_first_sample_the_guess_misses_is_continued_backwards_from_its_neighbour():
    """Continuation runs both ways along the trajectory: a thin ellipse turned to phi_O = 1.0
    rad (Newton from the circle guess misses, as in the forward case) before a converged sample
    at 0.8 rad takes the root next to that neighbour's, not the multi-start's root nearest the
    circle guess ((-0.38, 2.44) rad, against (1.07, 4.01) here): one branch along a trajectory."""
    shape, n, z = Ellipse(0.14, 0.06), 2, np.zeros(2)
    fr = np.column_stack([z, np.full(n, 4.2)])
    f_r, m_r, f_cc = (fr, 0 * fr, 0 * fr), (np.full(n, 0.05), z, z), (np.full(n, 10.0), z, z)
    phi_o = (np.array([1.0, 0.8]), z, z)
    assert converges_from_circle_guess(shape, f_r, m_r, f_cc, phi_o) == [False, True]
    plan = cg.general_shape(shape, f_r, m_r, f_cc, phi_o, np.array([0.0, 0.01]))
    assert plan.exact.all()
    assert_continued(shape, plan, f_r, m_r, f_cc, phi_o, i=0, j=1)


def test_a_moment_no_squeeze_can_hold_keeps_the_moment_free_contacts_flagged():
    """A disc with m_r = 10 N m, f_r = 1 mN up and f_cc^d = 1 mN: Eqs. (31)-(34) have no root
    (m_r != 0 on a disc), and no contacts within the box can balance it at all, since each palm
    would need about m_r / (2 R) = 50 N of friction on about a millinewton of normal force
    (beyond even the split's 89.94 deg cones). The sample keeps the moment-free contacts of
    Figure 6, not exact, with NaN forces, with or without sample times."""
    from planner.shapes import Circle

    shape = Circle(0.1)
    for n, t in ((1, None), (2, np.array([0.0, 0.1]))):
        z = np.zeros(n)
        fr = np.column_stack([z, 1e-3 + z])
        f_r, m_r, f_cc, phi_o = (fr, 0 * fr, 0 * fr), (10.0 + z, z, z), (1e-3 + z, z, z), (z,) * 3
        g = circle_closed_form(f_r, f_cc)
        assert cg.minimax_contacts(shape, np.array([g.phi1[0], g.phi2[0]]), fr[0], 10.0, 1e-3,
                                   0.0) is None
        plan = cg.general_shape(shape, f_r, m_r, f_cc, phi_o, t)
        assert not plan.exact.any() and np.isnan(np.r_[plan.force1, plan.force2]).all()
        np.testing.assert_array_equal(np.c_[plan.phi1, plan.phi2], np.c_[g.phi1, g.phi2])
        assert np.isfinite(np.r_[plan.phi1_dot, plan.phi2_ddot]).all()


def test_contacts_do_not_depend_on_the_size_of_the_load():
    """Newton's tolerances are relative to each sample's load: in one batch, loads of 1e-4,
    1 and 1e4 times (0.5, 4.2) N, 0.03 N m with f_cc^d = 8 N in proportion give the same
    contacts (to 1e-12 rad), forces in proportion, and each sample balances Eqs. (31)-(33)
    to 1e-13 of its own load."""
    shape, k = Ellipse(0.12, 0.09), np.array([1.0, 1e4, 1e-4])
    z = np.zeros(3)
    fr, mr, fc, po = np.array([0.5, 4.2]) * k[:, None], 0.03 * k, 8.0 * k, np.full(3, 0.3)
    plan = cg.general_shape(shape, (fr, 0 * fr, 0 * fr), (mr, z, z), (fc, z, z), (po, z, z))
    assert plan.exact.all()
    np.testing.assert_allclose(plan.phi1, plan.phi1[0], atol=1e-12)
    np.testing.assert_allclose(plan.phi2, plan.phi2[0], atol=1e-12)
    np.testing.assert_allclose(plan.force1 / k, plan.force1[0], rtol=1e-12)
    np.testing.assert_allclose(plan.force2 / k, plan.force2[0], rtol=1e-12)
    zz = np.column_stack([plan.phi1, plan.phi2, plan.force1, plan.force2])
    res = [np.abs(cg.residual_and_jacobian(shape, zz, fr, mr, fc, po, np.full(3, c))[0]).max(1)
           for c in (0, 1)]
    assert (np.minimum(*res) < 1e-13 * k * 8.0).all()


def test_multi_start_rescues_each_sample_of_a_batch_with_its_own_root():
    """Two samples on the tilted ellipse that the circle guess both misses (so there is no
    converged neighbour to continue from): the multi-start picks, row by row, the root of each
    sample's own load, (0, pi - 0.7) rad with palm 2 critical and (0.2, pi - 0.4) rad with
    palm 1 critical, both found exact."""
    shape, phi_o = Ellipse(0.11, 0.07), 1.5
    roots = np.array([[0.0, np.pi - 0.7, 9.0, 6.0], [0.2, np.pi - 0.4, 3.0, 5.0]])
    loads = [_load(shape, *r, phi_o, c) for r, c in zip(roots, (1, 0))]
    f_r = np.array([ld[0] for ld in loads])
    z = np.zeros(2)
    m_r, f_cc = np.array([ld[1] for ld in loads]), np.array([ld[2] for ld in loads])
    guess = circle_closed_form((f_r, 0 * f_r, 0 * f_r), (f_cc, z, z))
    z0 = np.column_stack([guess.phi1, guess.phi2, guess.force1, guess.force2])
    assert not cg._solve_exact(shape, z0, f_r, m_r, f_cc, z + phi_o)[1].any()
    plan = cg.general_shape(shape, (f_r, 0 * f_r, 0 * f_r), (m_r, z, z), (f_cc, z, z),
                            (z + phi_o, z, z))
    assert plan.exact.all()
    got = np.column_stack([plan.phi1, plan.phi2, plan.force1, plan.force2])
    got[:, :2] = roots[:, :2] + (got[:, :2] - roots[:, :2] + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(got, roots, atol=1e-9)


def test_a_load_that_is_mostly_a_moment_is_solved_exactly():
    """A couple turning a thin ellipse (0.14 x 0.06 m at phi_O = 1.4 rad): |f_1| = |f_2| = 6 N
    at (-0.6, 2.5) rad leave f_r = (0.15, 0.20) N but m_r = -0.92 N m, so |m_r| / R_mean is
    twice |f_r| + f_cc^d; Newton's load scale (a sum of magnitudes, Eqs. (31)-(33) in newtons)
    still accepts the root, found to 1e-12."""
    shape, phi_o = Ellipse(0.14, 0.06), 1.4
    root = np.array([-0.6, 2.5, 6.0, 6.0])
    f_r, m_r, f_cc = _load(shape, *root, phi_o, 0)
    assert abs(m_r) / shape.mean_radius > 1.9 * (np.linalg.norm(f_r) + f_cc)
    z1, f_r1 = np.zeros(1), f_r[None]
    plan = cg.general_shape(shape, (f_r1, 0 * f_r1, 0 * f_r1), (np.array([m_r]), z1, z1),
                            (np.array([f_cc]), z1, z1), (np.array([phi_o]), z1, z1))
    assert plan.exact.tolist() == [True]
    np.testing.assert_allclose([plan.phi1[0], plan.phi2[0], plan.force1[0], plan.force2[0]],
                               root, atol=1e-12)
