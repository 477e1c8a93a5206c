"""Physics of the plan on the paper's scenario (Section 5.1) and on generated loads."""

import copy

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import planner
from planner.contact_location import cross2
from planner.models import SampleStatus

R = 0.11
M = 0.43


def test_paper_plan_is_optimal_everywhere(paper_plan):
    assert paper_plan.status.value == "optimal"
    assert len(paper_plan.t) == 8001
    assert set(paper_plan.sample_status.tolist()) == {SampleStatus.ok.value}


def test_eq29_eq30_balance_residual_closed_form(paper_plan):
    """f1 + f2 = f_r and rho1 x f1 + rho2 x f2 = m_r to 1e-9 (Eqs. (29)-(30))."""
    f1, f2 = paper_plan.array("f1"), paper_plan.array("f2")
    fr = paper_plan.array("resultant_force")
    centre = paper_plan.array("pose")[:, :2]
    r1 = paper_plan.array("contact1") - centre
    r2 = paper_plan.array("contact2") - centre
    moment = cross2(r1, f1) + cross2(r2, f2)
    assert np.abs(f1 + f2 - fr).max() <= 1e-9
    assert np.abs(moment - paper_plan.array("resultant_moment")).max() <= 1e-9
    assert paper_plan.solver.max_balance_residual <= 1e-9


def test_eq6_resultant_from_desired_motion(paper_plan):
    """f_r = m (r_ddot - g) for the sinusoid of Eq. (35)."""
    t = paper_plan.array("t")
    w = 2 * np.pi / 4.0
    acc = 0.2 * w**2 * np.cos(w * t)
    fr = paper_plan.array("resultant_force")
    np.testing.assert_allclose(fr[:, 0], M * acc, atol=1e-12)
    np.testing.assert_allclose(fr[:, 1], M * 9.81, atol=1e-12)


def test_eq19_critical_force_equals_desired(paper_plan):
    np.testing.assert_allclose(paper_plan.array("f_cc"), 10.0, atol=1e-9)
    e12 = paper_plan.array("e12")
    a1 = np.einsum("ij,ij->i", paper_plan.array("f1"), e12)
    a2 = -np.einsum("ij,ij->i", paper_plan.array("f2"), e12)
    np.testing.assert_allclose(np.minimum(a1, a2), paper_plan.array("f_cc"), atol=1e-12)
    # Figure 6: for the circle both components equal f_cc^d (Eqs. (33)-(34) with equality).
    np.testing.assert_allclose(a1, 10.0, atol=1e-9)
    np.testing.assert_allclose(a2, 10.0, atol=1e-9)


def test_zero_friction_angle_at_planned_contacts(paper_plan):
    assert np.abs(paper_plan.array("friction_angle1")).max() < 1e-12
    assert np.abs(paper_plan.array("friction_angle2")).max() < 1e-12
    np.testing.assert_allclose(paper_plan.array("friction_margin"), np.arctan(0.5), atol=1e-12)


def test_equal_load_sharing(paper_plan):
    fr = paper_plan.array("resultant_force")
    u = fr / np.linalg.norm(fr, axis=1)[:, None]
    half = 0.5 * np.linalg.norm(fr, axis=1)
    np.testing.assert_allclose(np.einsum("ij,ij->i", paper_plan.array("f1"), u), half, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", paper_plan.array("f2"), u), half, atol=1e-12)
    # e12 perpendicular to f_r (Figure 6)
    assert np.abs(np.einsum("ij,ij->i", paper_plan.array("e12"), u)).max() < 1e-12


def test_normals_consistent_with_phi(paper_plan):
    """n_i = (cos phi_i, sin phi_i) and P_i = r_O - R n_i for the ball; forces along n_i."""
    centre = paper_plan.array("pose")[:, :2]
    for i in (1, 2):
        phi = paper_plan.array(f"phi{i}")
        n = np.column_stack([np.cos(phi), np.sin(phi)])
        np.testing.assert_allclose(paper_plan.array(f"contact{i}"), centre - R * n, atol=1e-15)
        f = paper_plan.array(f"f{i}")
        np.testing.assert_allclose(
            np.einsum("ij,ij->i", f, n), np.linalg.norm(f, axis=1), rtol=1e-12
        )
        np.testing.assert_allclose(paper_plan.array(f"normal_force{i}"), np.linalg.norm(f, axis=1),
                                   rtol=1e-12)
    # Robot 1 on the left, palm normal pointing right; robot 2 on the right.
    assert np.all(np.cos(paper_plan.array("phi1")) > 0.9)
    assert np.all(np.cos(paper_plan.array("phi2")) < -0.9)


def test_eq17_force_closure_holds(paper_plan):
    assert np.all(paper_plan.array("force_closure").astype(bool))


def test_phi_derivatives_agree_with_differentiating_phi(paper_plan):
    t = paper_plan.array("t")
    for i in (1, 2):
        phi = paper_plan.array(f"phi{i}")
        d1 = np.gradient(phi, t, edge_order=2)
        d2 = np.gradient(paper_plan.array(f"phi{i}_dot"), t, edge_order=2)
        # central differences at dt = 1 ms: O(dt^2) ~ 1e-7 of the rate's scale
        np.testing.assert_allclose(paper_plan.array(f"phi{i}_dot")[1:-1], d1[1:-1], atol=1e-7)
        np.testing.assert_allclose(paper_plan.array(f"phi{i}_ddot")[1:-1], d2[1:-1], atol=1e-7)
        assert np.abs(paper_plan.array(f"phi{i}_dot")).max() > 0.05  # the test has teeth


def _static_request(gravity, wrench=(0.0, 0.0, 0.0), mass=M, fcc=10.0, mu=0.5):
    return {
        "object": {"shape": {"kind": "circle", "radius": R}, "mass": mass},
        "friction_coefficient": mu,
        "critical_force": fcc,
        "gravity": list(gravity),
        "external_wrench": list(wrench),
        "trajectory": {"kind": "sinusoid", "amplitude": 0.0, "duration": 0.05, "rate": 100.0},
    }


loads = st.tuples(
    st.floats(-30, 30), st.floats(-30, 30), st.floats(0.05, 5.0), st.floats(1.0, 50.0)
).filter(lambda v: np.hypot(v[0], v[1]) > 0.5)


@settings(max_examples=40, deadline=None)
@given(loads, st.floats(0.1, 10.0))
def test_property_forces_scale_with_the_load(load, k):
    gx, gy, mass, fcc = load
    base = planner.plan(_static_request((gx, gy), mass=mass, fcc=fcc))
    scaled = planner.plan(_static_request((gx, gy), mass=k * mass, fcc=k * fcc))
    np.testing.assert_allclose(scaled.array("f1"), k * base.array("f1"), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(scaled.array("phi1"), base.array("phi1"), atol=1e-9)
    assert base.solver.max_balance_residual <= 1e-9 * (1 + mass * np.hypot(gx, gy))


@settings(max_examples=40, deadline=None)
@given(loads, st.floats(-np.pi, np.pi))
def test_property_forces_rotate_with_the_scene(load, theta):
    gx, gy, mass, fcc = load
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    base = planner.plan(_static_request((gx, gy), mass=mass, fcc=fcc))
    g2 = rot @ np.array([gx, gy])
    turned = planner.plan(_static_request(g2, mass=mass, fcc=fcc))
    for name in ("f1", "f2"):
        np.testing.assert_allclose(turned.array(name), base.array(name) @ rot.T, atol=1e-9)
    dphi = np.angle(np.exp(1j * (turned.array("phi1") - base.array("phi1") - theta)))
    assert np.abs(dphi).max() < 1e-9


@settings(max_examples=30, deadline=None)
@given(loads, st.tuples(st.floats(-20, 20), st.floats(-20, 20)))
def test_property_external_force_enters_eq29(load, w):
    gx, gy, mass, fcc = load
    assume(np.hypot(gx * mass - w[0], gy * mass - w[1]) >= 0.5)
    p = planner.plan(_static_request((gx, gy), wrench=(w[0], w[1], 0.0), mass=mass, fcc=fcc))
    f = p.array("f1") + p.array("f2")
    np.testing.assert_allclose(f, np.broadcast_to(-mass * np.array([gx, gy]) - np.array(w), f.shape),
                               atol=1e-9)
    np.testing.assert_allclose(p.array("f_cc"), fcc, atol=1e-9)


def test_sampled_trajectory_matches_the_sinusoid(short_request):
    """A sampled Eq. (35) through the quintic interpolant gives the same plan away from the ends."""
    req = copy.deepcopy(short_request)
    req["trajectory"] = {"kind": "sinusoid", "duration": 2.0, "rate": 200.0}
    exact = planner.plan(req)
    t = exact.array("t")
    pose = exact.array("pose")
    req["trajectory"] = {"kind": "samples", "t": t.tolist(), "x": pose[:, 0].tolist(),
                         "y": pose[:, 1].tolist(), "phi": pose[:, 2].tolist()}
    sampled = planner.plan(req)
    inner = slice(20, -20)
    np.testing.assert_allclose(sampled.array("pose_ddot")[inner], exact.array("pose_ddot")[inner],
                               atol=1e-7)
    np.testing.assert_allclose(sampled.array("phi1")[inner], exact.array("phi1")[inner], atol=1e-8)
    np.testing.assert_allclose(sampled.array("phi1_dot")[inner], exact.array("phi1_dot")[inner],
                               atol=1e-5)


def test_at_rest_end_condition_zeroes_velocity_and_acceleration():
    t = np.linspace(0, 1, 21)
    x = 0.1 * (1 - np.cos(np.pi * t))
    req = _static_request((0, -9.81))
    req["trajectory"] = {"kind": "samples", "t": t.tolist(), "x": x.tolist(),
                         "y": [0.3] * 21, "phi": [0.0] * 21, "end_condition": "at-rest"}
    p = planner.plan(req)
    for k in (0, -1):
        assert abs(p.array("pose_dot")[k, 0]) < 1e-12
        assert abs(p.array("pose_ddot")[k, 0]) < 1e-12


def test_per_sample_critical_force_and_its_rates():
    t = np.linspace(0, 1, 101)
    req = _static_request((0, -9.81))
    req["trajectory"] = {"kind": "sinusoid", "amplitude": 0.0, "duration": 1.0, "rate": 100.0}
    req["critical_force"] = (5 + 2 * np.sin(2 * np.pi * t)).tolist()
    p = planner.plan(req)
    np.testing.assert_allclose(p.array("f_cc"), req["critical_force"], atol=1e-9)
    d = np.gradient(p.array("phi1"), p.array("t"), edge_order=2)
    np.testing.assert_allclose(p.array("phi1_dot")[5:-5], d[5:-5], atol=2e-3)


def test_eq30_resultant_moment_from_spin_and_external_moment():
    """m_r = I_O phi_O_ddot - w_m (Eq. (30) with Eq. (6)'s rotational row)."""
    n = 41
    t = np.linspace(0, 1, n)
    w = 2 * np.pi
    phi = 0.2 * np.sin(w * t)
    req = {"object": {"mass": M, "inertia": 0.004}, "external_wrench": [0.0, 0.0, 0.03],
           "trajectory": {"kind": "samples", "t": t.tolist(), "x": [0.2] * n, "y": [0.3] * n,
                          "phi": phi.tolist()}}
    p = planner.plan(req)
    inner = slice(8, -8)  # away from the spline ends
    expected = 0.004 * (-0.2 * w**2 * np.sin(w * t)) - 0.03
    np.testing.assert_allclose(p.array("resultant_moment")[inner], expected[inner], atol=2e-4)
    np.testing.assert_allclose(p.array("pose_ddot")[inner, 2], -0.2 * w**2 * np.sin(w * t)[inner],
                               rtol=0, atol=0.05)


def test_eq17_force_closure_fails_when_mu_is_below_the_grasp_angle():
    """mu = 0.1 and f_cc^d = 1 N under a 4.2 N weight: the planned normals sit 64 deg off
    e12, outside atan(0.1) = 5.7 deg, so Eq. (17) fails while the forces still lie on
    the normals (the plan is valid, but not robust to disturbances, Figure 5(b))."""
    p = planner.plan(_static_request((0, -9.81), fcc=1.0, mu=0.1))
    assert not np.any(p.array("force_closure").astype(bool))
    np.testing.assert_allclose(p.array("friction_margin"), np.arctan(0.1), atol=1e-12)
    e12, phi1 = p.array("e12"), p.array("phi1")
    angle = np.arccos(e12[:, 0] * np.cos(phi1) + e12[:, 1] * np.sin(phi1))
    np.testing.assert_allclose(angle, np.arctan2(M * 9.81 / 2, 1.0), atol=1e-9)
