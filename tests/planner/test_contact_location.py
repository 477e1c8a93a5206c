"""Contact-location planning, Eqs. (31)-(34), for the circle and for other convex shapes."""

import copy

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import planner
from planner.contact_location import (
    contact_geometry,
    cross2,
    general_shape,
    residual_and_jacobian,
)
from planner.shapes import Ellipse


def _ellipse_request(paper_request, a, b, duration=4.0, rate=1000.0):
    """The paper's request on an ellipse; by default one period of its motion (4 s)."""
    req = copy.deepcopy(paper_request)
    req["object"] = {"shape": {"kind": "ellipse", "semi_axes": [a, b]}, "mass": 0.43}
    req["trajectory"]["duration"] = duration
    req["trajectory"]["rate"] = rate
    return req


def _eq31_to_34(plan, shape):
    """Residuals of (31), (32), (33) and the margin of (34) from the plan's own columns."""
    pose = plan.array("pose")
    f1, f2 = plan.array("f1"), plan.array("f2")
    n1 = np.column_stack([np.cos(plan.array("phi1")), np.sin(plan.array("phi1"))])
    n2 = np.column_stack([np.cos(plan.array("phi2")), np.sin(plan.array("phi2"))])
    F1, F2 = np.linalg.norm(f1, axis=1), np.linalg.norm(f2, axis=1)
    _, rho1, *_ = contact_geometry(shape, plan.array("phi1"), pose[:, 2])
    _, rho2, *_ = contact_geometry(shape, plan.array("phi2"), pose[:, 2])
    e12 = plan.array("e12")
    r31 = F1[:, None] * n1 + F2[:, None] * n2 - plan.array("resultant_force")
    r32 = (F1 * (rho1[:, 0] * n1[:, 1] - rho1[:, 1] * n1[:, 0])
           + F2 * (rho2[:, 0] * n2[:, 1] - rho2[:, 1] * n2[:, 0]) - plan.array("resultant_moment"))
    a1 = np.einsum("ij,ij->i", f1, e12)
    a2 = -np.einsum("ij,ij->i", f2, e12)
    r33 = np.minimum(a1, a2) - plan.array("f_cc_desired")
    return np.abs(r31).max(), np.abs(r32).max(), np.abs(r33).max(), np.maximum(a1, a2) - 10.0


@pytest.mark.parametrize("axes", [(0.12, 0.10), (0.14, 0.08), (0.10, 0.13)])
def test_eq31_34_ellipse_solution_to_1e9(paper_request, axes):
    # one period (4 s) at 250 Hz: the residuals are per sample, and Newton continues from
    # neighbours 4x farther apart than at the paper's 1 kHz
    plan = planner.plan(_ellipse_request(paper_request, *axes, rate=250.0))
    assert set(plan.sample_status.tolist()) == {"ok"}
    r31, r32, r33, margin34 = _eq31_to_34(plan, Ellipse(*axes))
    assert r31 <= 1e-9 and r32 <= 1e-9 and r33 <= 1e-9
    assert margin34.min() >= -1e-9  # Eq. (34), sign restored
    # forces along the normals: zero friction angle
    assert np.abs(plan.array("friction_angle1")).max() < 1e-9
    assert np.abs(plan.array("friction_angle2")).max() < 1e-9
    # the contacts lie on the ellipse
    pose = plan.array("pose")
    for i in (1, 2):
        p = plan.array(f"contact{i}") - pose[:, :2]
        np.testing.assert_allclose((p[:, 0] / axes[0]) ** 2 + (p[:, 1] / axes[1]) ** 2, 1.0, atol=1e-12)


def test_ellipse_with_equal_axes_equals_the_circle_closed_form(paper_request):
    circle = planner.plan(_ellipse_request(paper_request, 0.11, 0.11, rate=250.0) | {
        "object": paper_request["object"]})
    ellipse = planner.plan(_ellipse_request(paper_request, 0.11, 0.11, rate=250.0))
    for name in ("phi1", "phi2", "phi1_dot", "phi2_ddot", "f1", "f2", "contact1"):
        np.testing.assert_allclose(ellipse.array(name), circle.array(name), atol=1e-9)


def test_nearly_circular_ellipse_is_a_singular_limit(paper_request):
    """a -> b is not a continuous limit: any eccentricity pins the contacts by Eq. (32).

    On a circle every normal force passes through the centre, so (32) is void and
    the contacts roll with the load (Figure 6). On an ellipse, however slightly
    eccentric, (32) only holds near the symmetric pair; as f_r tilts, the
    non-critical contact takes the extra squeeze instead of rolling. Found while
    testing; the plan still satisfies (31)-(34) exactly.
    """
    axes = (0.1101, 0.1099)
    near = planner.plan(_ellipse_request(paper_request, *axes, 1.0, 100.0))
    circle = planner.plan(_ellipse_request(paper_request, 0.11, 0.11, 1.0, 100.0))
    assert set(near.sample_status.tolist()) == {"ok"}
    assert max(_eq31_to_34(near, Ellipse(*axes))[:3]) <= 1e-9
    assert np.ptp(near.array("phi1")) < 0.2 * np.ptp(circle.array("phi1"))


def test_ellipse_rates_agree_with_differentiating_phi_away_from_critical_switches(paper_request):
    plan = planner.plan(_ellipse_request(paper_request, 0.14, 0.08))
    t = plan.array("t")
    e12 = plan.array("e12")
    a1 = np.einsum("ij,ij->i", plan.array("f1"), e12)
    a2 = -np.einsum("ij,ij->i", plan.array("f2"), e12)
    critical = (a2 < a1 - 1e-9).astype(int)
    switches = np.flatnonzero(np.diff(critical))
    assert len(switches) == 2  # f_r's tilt changes side at t = 1, 3 s: Eq. (20)'s kink
    keep = np.ones(len(t), dtype=bool)
    keep[:2] = keep[-2:] = False
    for s in switches:
        keep[s - 2:s + 3] = False
    for i in (1, 2):
        d1 = np.gradient(plan.array(f"phi{i}"), t, edge_order=2)
        d2 = np.gradient(plan.array(f"phi{i}_dot"), t, edge_order=2)
        np.testing.assert_allclose(plan.array(f"phi{i}_dot")[keep], d1[keep], atol=1e-7)
        np.testing.assert_allclose(plan.array(f"phi{i}_ddot")[keep], d2[keep], atol=1e-6)


def test_residual_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    shape = Ellipse(0.15, 0.09)
    n = 20
    z = np.column_stack([rng.uniform(-0.5, 0.5, n), np.pi + rng.uniform(-0.5, 0.5, n),
                         rng.uniform(5, 15, n), rng.uniform(5, 15, n)])
    fr, mr, fc, po = rng.normal(size=(n, 2)), rng.normal(size=n), rng.uniform(1, 5, n), rng.normal(size=n)
    for critical in (0, 1):
        crit = np.full(n, critical)
        _, J = residual_and_jacobian(shape, z, fr, mr, fc, po, crit)
        h = 1e-6
        for k in range(4):
            dz = np.zeros(4)
            dz[k] = h
            rp, _ = residual_and_jacobian(shape, z + dz, fr, mr, fc, po, crit)
            rm, _ = residual_and_jacobian(shape, z - dz, fr, mr, fc, po, crit)
            np.testing.assert_allclose(J[:, :, k], (rp - rm) / (2 * h), atol=1e-6, rtol=1e-6)


def test_circle_with_angular_acceleration_has_no_exact_solution(paper_request):
    """m_r != 0 on a circle: (31)-(34) have no root (the paper notes it); flagged, and the
    moment-free contacts of Figure 6 are kept while friction supplies the moment."""
    req = copy.deepcopy(paper_request)
    n = 21
    t = np.linspace(0, 1, n)
    req["trajectory"] = {"kind": "samples", "t": t.tolist(), "x": [0.2] * n, "y": [0.3] * n,
                         "phi": (0.3 * np.sin(2 * np.pi * t)).tolist()}
    plan = planner.plan(req)
    m_r = plan.array("resultant_moment")
    moving = np.abs(m_r) > 1e-9
    assert moving.sum() > 10
    assert np.all(plan.sample_status[moving] == "no_exact_solution")
    # still a valid allocation: balance, f_cc, inside the cones, with friction now
    assert plan.solver.max_balance_residual < 1e-9
    np.testing.assert_allclose(plan.array("f_cc"), 10.0, atol=1e-9)
    alpha = np.maximum(np.abs(plan.array("friction_angle1")), np.abs(plan.array("friction_angle2")))
    assert np.all(alpha[moving] > 0) and np.all(alpha < np.arctan(0.5))
    # the contacts are those of Figure 6 for the same f_r: e12 perpendicular to f_r
    fr = plan.array("resultant_force")
    assert np.abs(np.einsum("ij,ij->i", plan.array("e12"), fr)).max() < 1e-9
    # the tangential forces supply m_r: sum of rho x f = m_r
    centre = plan.array("pose")[:, :2]
    moment = sum(cross2(plan.array(f"contact{i}") - centre, plan.array(f"f{i}")) for i in (1, 2))
    np.testing.assert_allclose(moment, m_r, atol=1e-12)


def test_minimax_fallback_on_an_ellipse_beats_the_moment_free_contacts():
    """An ellipse with an external moment too large for (31)-(34): the bounded minimax
    contacts have a smaller larger-friction-angle than the moment-free guess."""
    from planner.contact_location import _minimax_objective, circle_closed_form, minimax_contacts

    shape = Ellipse(0.12, 0.10)
    fr = np.array([0.0, 4.2])
    z3 = np.zeros((1, 2))
    g = circle_closed_form((fr[None], z3, z3), (np.array([10.0]), np.zeros(1), np.zeros(1)))
    z0 = np.array([g.phi1[0], g.phi2[0]])
    m_r = 0.05
    p = minimax_contacts(shape, z0, fr, m_r, 10.0, 0.0)
    assert p is not None and np.all(np.abs(p - z0) <= 0.1 + 1e-12)
    best = _minimax_objective(shape, p[None], fr, m_r, 10.0, 0.0)[0]
    guess = _minimax_objective(shape, z0[None], fr, m_r, 10.0, 0.0)[0]
    assert best < guess
    # and no point of a fine grid over the same box does better by more than 1e-4 rad
    o = np.linspace(-0.1, 0.1, 201)
    grid = np.stack(np.meshgrid(o, o, indexing="ij"), axis=-1).reshape(-1, 2) + z0
    assert best <= _minimax_objective(shape, grid, fr, m_r, 10.0, 0.0).min() + 1e-4


def test_weightless_oscillation_flags_the_resultant_reversal(paper_request):
    """g = 0: f_r = m x_ddot passes through zero at t = 1, 3, 5, 7 s and e12 must turn by
    90 deg there (Figure 6's rule is singular); those samples are flagged, not ok."""
    req = copy.deepcopy(paper_request)
    req["gravity"] = [0.0, 0.0]
    req["trajectory"]["rate"] = 100.0
    req["robots"] = None  # the contact rule alone: the turned palms are out of the arms' reach
    plan = planner.plan(req)
    t = plan.array("t")
    flagged = t[plan.sample_status == "singular"]
    assert len(flagged) >= 4
    for crossing in (1.0, 3.0, 5.0, 7.0):
        assert np.min(np.abs(flagged - crossing)) <= 0.011
    jumps = np.abs(np.diff(plan.array("phi1")))
    big = np.flatnonzero(jumps > 0.5)
    for k in big:  # every jump of the plan sits on a flagged sample
        assert "singular" in (plan.sample_status[k], plan.sample_status[k + 1])


def _roots_by_search(shape, f_r, m_r, f_cc, phi_o, grid=240, polish=6):
    """Roots of Eqs. (31)-(34) with F_1, F_2 > 0, by a search independent of the planner.

    For palm angles (phi_1, phi_2) on a ``grid`` x ``grid`` lattice, Eq. (31) gives F_1,
    F_2 (Cramer's rule); Eqs. (32) and (33) are then two residuals in two unknowns. The
    ``polish`` lattice points of least residual, per critical contact, go to scipy's
    ``least_squares``; a root counts if it holds to 1e-9 with F_1, F_2 > 0 and Eq. (34).
    """
    from scipy.optimize import least_squares

    def reduced(p1, p2, critical):
        po = np.full(np.shape(p1), phi_o)
        n1, rho1, *_ = contact_geometry(shape, p1, po)
        n2, rho2, *_ = contact_geometry(shape, p2, po)
        det = cross2(n1, n2)
        F1, F2 = cross2(f_r, n2) / det, cross2(n1, f_r) / det  # Eq. (31)
        d = rho2 - rho1
        e = d / np.linalg.norm(d, axis=-1, keepdims=True)
        along = np.stack([F1 * np.einsum("...i,...i", n1, e),
                          -F2 * np.einsum("...i,...i", n2, e)])
        r32 = F1 * cross2(rho1, n1) + F2 * cross2(rho2, n2) - m_r  # Eq. (32)
        r33 = along[critical] - f_cc  # Eq. (33)
        return r32, r33, F1, F2, along[1 - critical]

    lattice = np.linspace(-np.pi, np.pi, grid, endpoint=False)
    P1, P2 = (x.ravel() for x in np.meshgrid(lattice, lattice + np.pi / grid, indexing="ij"))
    roots = []
    for critical in (0, 1):
        with np.errstate(all="ignore"):
            r32, r33, F1, F2, other = reduced(P1, P2, critical)
        q = np.where((F1 > 0) & (F2 > 0) & (other > 0.5 * f_cc), np.hypot(r32, r33), np.inf)
        for k in np.argsort(q)[:polish]:
            if not np.isfinite(q[k]):
                break
            fit = least_squares(lambda p, c=critical: np.array(reduced(p[0], p[1], c)[:2]),
                                [P1[k], P2[k]], xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=100)
            r32k, r33k, F1k, F2k, otherk = reduced(fit.x[0], fit.x[1], critical)
            if (max(abs(r32k), abs(r33k)) < 1e-9 * (1 + f_cc) and min(F1k, F2k) > 0
                    and otherk >= f_cc * (1 - 1e-9)):  # Eq. (34)
                roots.append((*fit.x, F1k, F2k))
    return roots


@settings(max_examples=25, deadline=None)
@given(st.floats(0.06, 0.2), st.floats(0.06, 0.2), st.floats(-1.0, 1.0), st.floats(2.0, 30.0))
@example(0.1015625, 0.09375, 0.75, 2.0)  # found by hypothesis: no root exists (below)
def test_property_ellipse_static_grasp_satisfies_eq31_34_or_has_no_root(a, b, phi_o, fcc):
    """Hypothesis-generated ellipses, orientations and critical forces holding the weight.

    An exact sample satisfies Eqs. (31)-(34); a sample flagged ``no_exact_solution`` has
    no root an independent search finds. A static grasp need not have one: a 0.2031 x
    0.1875 m ellipse at phi_O = 0.75 rad with f_cc^d = 2 N under its 4.9 N weight has
    none (roots at 0.3 rad, or from f_cc^d = 2.5 N on), the example pinned above.
    """
    req = {
        "object": {"shape": {"kind": "ellipse", "semi_axes": [a, b]}, "mass": 0.5},
        "critical_force": fcc,
        "trajectory": {"kind": "sinusoid", "amplitude": 0.0, "phi": phi_o, "duration": 0.02,
                       "rate": 100.0},
        "robots": None,  # Eqs. (31)-(34) alone; the arms' reach is tested in test_reach.py
    }
    plan = planner.plan(req)
    status = set(plan.sample_status.tolist())
    assert len(status) == 1 and status <= {"ok", "no_exact_solution"}, status  # static
    if status == {"ok"}:
        r31, r32, r33, _ = _eq31_to_34(plan, Ellipse(a, b))
        assert max(r31, r32, r33) <= 1e-8 * (1 + fcc)
        assert plan.solver.max_balance_residual <= 1e-9 * (1 + fcc)
    else:
        roots = _roots_by_search(Ellipse(a, b), plan.array("resultant_force")[0],
                                 plan.array("resultant_moment")[0], fcc, phi_o)
        assert roots == [], f"the planner missed the roots (phi1, phi2, F1, F2) {roots}"


def _turning(n):
    t = np.linspace(0.0, 1.0, n)
    return t, (np.pi * t, np.full(n, np.pi), 0 * t)


def _rocking(n, amp=1.3, w=2 * np.pi):
    t = np.linspace(0.0, 1.0, n)
    return t, (amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w**2 * np.sin(w * t))


@pytest.mark.parametrize(("motion", "n"), [(_turning, 401), (_rocking, 201)],
                         ids=["turned-by-pi", "rocked-1.3-rad"])
def test_an_ellipse_keeps_its_contacts_on_one_branch(motion, n):
    """A 0.14 x 0.08 m ellipse turned by pi rad in 1 s (400 steps of 2.5 ms), or rocked by
    +-1.3 rad at 1 Hz (200 steps), under a constant 4.2 N load, f_cc^d = 10 N. On the way the
    root nearest the circle guess changes branch (the palms jumped 1.48 and 1.56 rad between
    two samples, the critical contact swapping), while the branch the plan is on goes on.
    The plan must stay on it: every sample exact by Eqs. (31)-(34), no palm stepping more
    than twice the object's own largest step, and the rates the derivative of the angles.
    Rocking turns back, so a straight-line prediction along the branch misses there and
    single samples are continued instead."""
    shape = Ellipse(0.14, 0.08)
    t, po = motion(n)
    z = np.zeros(n)
    fr = np.column_stack([z, np.full(n, 4.2)])
    plan = general_shape(shape, (fr, 0 * fr, 0 * fr), (z, z, z), (np.full(n, 10.0), z, z), po, t)
    assert plan.exact.all()
    phi = np.column_stack([plan.phi1, plan.phi2])
    assert np.abs(np.diff(phi, axis=0)).max() < 2 * np.abs(np.diff(po[0])).max()
    # Eqs. (31)-(34) from the boundary points (rho x n), not from the planner's h'
    n1, rho1, *_ = contact_geometry(shape, plan.phi1, po[0])
    n2, rho2, *_ = contact_geometry(shape, plan.phi2, po[0])
    f1, f2 = plan.force1[:, None] * n1, plan.force2[:, None] * n2
    assert np.abs(f1 + f2 - fr).max() < 1e-9  # Eq. (31) [N]
    moment = cross2(rho1, f1) + cross2(rho2, f2)
    assert np.abs(moment).max() < 1e-10  # Eq. (32), m_r = 0 [N m]
    e = (rho2 - rho1) / np.linalg.norm(rho2 - rho1, axis=1)[:, None]
    a1, a2 = np.einsum("ij,ij->i", f1, e), -np.einsum("ij,ij->i", f2, e)
    assert np.abs(np.minimum(a1, a2) - 10.0).max() < 1e-9  # Eq. (33) [N]
    assert plan.force1.min() > 0 and plan.force2.min() > 0  # pushing (Eq. (34) holds above)
    # rates: central differences, except across a switch of the critical contact (a kink of
    # phi(t), as where the rocking ellipse passes phi_O = 0)
    critical = (a2 < a1 - 1e-9).astype(int)
    keep = np.ones(n - 2, dtype=bool)
    for k in np.flatnonzero(np.diff(critical)):
        keep[max(k - 1, 0):k + 1] = False
    assert keep.sum() >= n - 6
    dt = t[1] - t[0]
    for col, rate in ((plan.phi1, plan.phi1_dot), (plan.phi2, plan.phi2_dot)):
        central = (col[2:] - col[:-2]) / (2 * dt)
        np.testing.assert_allclose(rate[1:-1][keep], central[keep],
                                   atol=2e-3 * np.abs(central).max())
