"""Contact-location planning, Eqs. (31)-(34), for the circle and for other convex shapes."""

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planner
from planner.contact_location import (
    contact_geometry,
    forces_at_contacts,
    friction_angles,
    residual_and_jacobian,
)
from planner.shapes import Ellipse


def _ellipse_request(paper_request, a, b, duration=8.0, rate=1000.0):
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
    plan = planner.plan(_ellipse_request(paper_request, *axes))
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
    circle = planner.plan(paper_request)
    ellipse = planner.plan(_ellipse_request(paper_request, 0.11, 0.11))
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
    assert len(switches) == 4  # f_r's tilt changes side at t = 1, 3, 5, 7 s: Eq. (20)'s kink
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
    """m_r != 0 on a circle: the paper notes (31)-(34) have no root; minimax contacts are used."""
    req = copy.deepcopy(paper_request)
    n = 21
    t = np.linspace(0, 1, n)
    req["trajectory"] = {"kind": "samples", "t": t.tolist(), "x": [0.2] * n, "y": [0.3] * n,
                         "phi": (0.3 * np.sin(2 * np.pi * t)).tolist()}
    plan = planner.plan(req)
    status = plan.sample_status
    m_r = plan.array("resultant_moment")
    assert np.all(status[np.abs(m_r) > 1e-9] == "no_exact_solution")
    # still a valid allocation: balance, f_cc, inside the cones
    assert plan.solver.max_balance_residual < 1e-9
    np.testing.assert_allclose(plan.array("f_cc"), 10.0, atol=1e-6)
    alpha = np.maximum(np.abs(plan.array("friction_angle1")), np.abs(plan.array("friction_angle2")))
    assert np.all(alpha[np.abs(m_r) > 1e-9] > 0)
    assert np.all(alpha < np.arctan(0.5))
    # the minimax contacts beat the circle closed form's contacts (which ignore m_r)
    from planner.shapes import Circle

    shape = Circle(0.11)
    i = int(np.argmax(np.abs(m_r)))
    fr = plan.array("resultant_force")[i:i + 1]
    u = np.array([fr[0, 1], -fr[0, 0]]) / np.linalg.norm(fr)
    f1 = 0.5 * fr[0] + 10 * u
    f2 = 0.5 * fr[0] - 10 * u
    p1, p2 = np.arctan2(f1[1], f1[0]), np.arctan2(f2[1], f2[0])
    best = np.inf
    for c in (0, 1):
        g1, g2, _ = forces_at_contacts(shape, np.array([p1]), np.array([p2]), fr, m_r[i:i + 1],
                                       np.array([10.0]), np.zeros(1), c)
        best = min(best, max(abs(friction_angles(g1, np.array([[np.cos(p1), np.sin(p1)]]))[0]),
                             abs(friction_angles(g2, np.array([[np.cos(p2), np.sin(p2)]]))[0])))
    assert alpha[i] <= best + 1e-9


@settings(max_examples=25, deadline=None)
@given(st.floats(0.06, 0.2), st.floats(0.06, 0.2), st.floats(-1.0, 1.0), st.floats(2.0, 30.0))
def test_property_ellipse_static_grasp_satisfies_eq31_34(a, b, phi_o, fcc):
    """Hypothesis-generated ellipses, orientations and critical forces holding the weight."""
    req = {
        "object": {"shape": {"kind": "ellipse", "semi_axes": [a, b]}, "mass": 0.5},
        "critical_force": fcc,
        "trajectory": {"kind": "sinusoid", "amplitude": 0.0, "phi": phi_o, "duration": 0.02,
                       "rate": 100.0},
    }
    plan = planner.plan(req)
    ok = plan.sample_status == "ok"
    if ok.any():
        r31, r32, r33, _ = _eq31_to_34(plan, Ellipse(a, b))
        assert max(r31, r32, r33) <= 1e-8
    assert plan.solver.max_balance_residual <= 1e-9
