"""The arms along a plan (planner/reach.py) on small analytic inputs, against hand formulas.

Written against the mutants of `make mutate` that survived the plan-level tests: the
contact point and its rates (finite differences of analytic signals), the rolling
coordinate d_i (d' = -(h + h'') psi'), the palm chain closed by the joint angles, the
Eq. (5) torques as inverse dynamics plus J_P' f at the contact, the reach annulus, the
link clearance (by hand for a disc, against a dense boundary for an ellipse) and the
order of the per-sample arm checks.
"""

import numpy as np
import pytest

from planner import arms, reach
from planner.models import RobotsModel
from planner.shapes import Circle, Ellipse

ELLIPSE = Ellipse(0.10, 0.07)
DISC = Circle(0.08)
T = np.linspace(0.0, 0.4, 401)  # dt = 1 ms
G = (0.0, -9.81)


def _pose(t):
    """Object pose (x, y, phi_O) and its first two derivatives, analytic, each (N, 3)."""
    s2, c2, s3, c3, s15, c15 = (np.sin(2 * t), np.cos(2 * t), np.sin(3 * t), np.cos(3 * t),
                                np.sin(1.5 * t), np.cos(1.5 * t))
    p0 = np.column_stack([0.2 + 0.02 * s2, 0.3 + 0.015 * c3, 0.2 * s15])
    p1 = np.column_stack([0.04 * c2, -0.045 * s3, 0.3 * c15])
    p2 = np.column_stack([-0.08 * s2, -0.135 * c3, -0.45 * s15])
    return p0, p1, p2


def _phi(t, which):
    """Palm angle phi_i and its rates (palm 1 on the left near 0, palm 2 near pi)."""
    if which == 1:
        return 0.05 + 0.3 * np.sin(4 * t), 1.2 * np.cos(4 * t), -4.8 * np.sin(4 * t)
    return np.pi - 0.1 + 0.08 * np.cos(t), -0.08 * np.sin(t), -0.08 * np.cos(t)


def _rot(v, a):
    c, s = np.cos(a), np.sin(a)
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]])


def _grad(y):
    return np.gradient(y, T, axis=0)


@pytest.mark.parametrize("shape", [ELLIPSE, DISC], ids=["ellipse", "disc"])
def test_contact_point_and_rolling_coordinate_against_finite_differences(shape):
    pose, phi = _pose(T), _phi(T, 1)
    (P, Pd, Pdd), (d, dd, ddd) = reach.contact_point_rates(shape, pose, phi)
    psi = phi[0] - pose[0][:, 2] + np.pi  # body normal angle at the contact
    np.testing.assert_allclose(P, pose[0][:, :2] + _rot(shape.boundary(psi), pose[0][:, 2]),
                               atol=1e-15)
    inner = slice(2, -2)
    np.testing.assert_allclose(Pd[inner], _grad(P)[inner], atol=2e-6)  # O(dt^2)
    np.testing.assert_allclose(Pdd[inner], _grad(Pd)[inner], atol=2e-5)
    assert np.abs(Pdd).max() > 0.1
    # rolling without slip: d' = -(h + h'') psi', d = 0 at the first sample
    rho = shape.h(psi) + shape.h(psi, 2)
    psi_d = phi[1] - pose[1][:, 2]
    np.testing.assert_allclose(dd, -rho * psi_d, rtol=1e-13)
    assert d[0] == 0.0
    np.testing.assert_allclose(dd[inner], _grad(d)[inner], atol=1e-6)  # d by trapezoids
    np.testing.assert_allclose(ddd[inner], _grad(dd)[inner], atol=2e-6)
    assert np.abs(ddd).max() > 0.01


def test_disc_rolling_coordinate_is_the_arc_rolled():
    """Section 2.3: for a disc d_i = R (phi_O - phi_i) + c_i."""
    pose, phi = _pose(T), _phi(T, 2)
    _, (d, _, _) = reach.contact_point_rates(DISC, pose, phi)
    rolled = (pose[0][:, 2] - pose[0][0, 2]) - (phi[0] - phi[0][0])
    np.testing.assert_allclose(d, DISC.radius * rolled, atol=1e-15)


def _motion(shape, which, arm=None, pose=None):
    arm = arm or (arms.robot1, arms.robot2)[which - 1]()
    pose = pose or _pose(T)
    phi = _phi(T, which)
    force = np.column_stack([3.0 + np.sin(T), 2.0 * np.cos(T)]) * (1 if which == 1 else -1)
    m = reach.arm_motion(shape, arm, arms.DEFAULT_ELBOWS[which - 1], G, pose, phi, force)
    return m, arm, pose, phi, force


@pytest.mark.parametrize("which", [1, 2])
@pytest.mark.parametrize("shape", [ELLIPSE, DISC], ids=["ellipse", "disc"])
def test_arm_motion_closes_the_chain_and_its_rates_are_derivatives(shape, which):
    m, arm, pose, phi, _ = _motion(shape, which)
    a = arm.as_dict()
    (P, _, _), (d, _, _) = reach.contact_point_rates(shape, pose, phi)
    E, n, t, ph = arms.palm_frame(m.theta.T, a)
    E, t = np.column_stack(E), np.column_stack(t)
    np.testing.assert_allclose(E, P - d[:, None] * t, atol=1e-12)  # palm centre E_i = P_i - d_i t_i
    np.testing.assert_allclose(ph, phi[0], atol=1e-12)
    assert np.sign(m.theta[:, 1]).tolist() == [arms.DEFAULT_ELBOWS[which - 1]] * len(T)
    inner = slice(2, -2)
    np.testing.assert_allclose(m.theta_dot[inner], _grad(m.theta)[inner], atol=1e-5)
    np.testing.assert_allclose(m.theta_ddot[inner], _grad(m.theta_dot)[inner], atol=1e-4)
    assert np.abs(m.theta_ddot).max() > 0.1
    # reach annulus of the wrist W = E - l3 n, by hand
    l1, l2, l3 = arm.lengths
    W = E - l3 * np.column_stack(n) - np.asarray(arm.base)
    r = np.linalg.norm(W, axis=1)
    np.testing.assert_allclose(m.reach_margin, np.minimum(l1 + l2 - r, r - abs(l1 - l2)),
                               atol=1e-12)
    assert (m.reach_margin > 0).all()


@pytest.mark.parametrize("which", [1, 2])
def test_eq5_torques_are_the_free_arm_dynamics_plus_jt_f_at_the_contact(which):
    """tau = D theta'' + b + J_P' f (Eq. (5)); the palm force acts at the contact P_i,
    whose moment arm about joint k is P_i - A_k (planar: tau_k += (P - A_k) x f)."""
    m, arm, pose, phi, force = _motion(ELLIPSE, which)
    a = arm.as_dict()
    free = np.column_stack(arms.inverse_dynamics(m.theta.T, m.theta_dot.T, m.theta_ddot.T, a, G))
    (P, _, _), _ = reach.contact_point_rates(ELLIPSE, pose, phi)
    pts = arms.joint_points(m.theta.T, a)
    jt_f = np.column_stack([(P[:, 0] - pts[k][0]) * force[:, 1] - (P[:, 1] - pts[k][1]) * force[:, 0]
                            for k in range(3)])
    np.testing.assert_allclose(m.tau, free + jt_f, atol=1e-10)
    assert (np.abs(jt_f).max(axis=0) > 1e-2).all() and np.abs(free).max() > 1.0


def test_out_of_reach_takes_the_nearest_wrist_and_flags_it():
    """Object 0.3 m further right: arm 1 cannot reach; theta stays finite, the wrist sits
    at the edge of the annulus and the margin says by how much it is out."""
    p0, p1, p2 = _pose(T)
    far = (p0 + [0.3, 0.0, 0.0], p1, p2)
    m, arm, pose, phi, _ = _motion(DISC, 1, pose=far)
    assert np.all(np.isfinite(m.theta)) and np.all(np.isfinite(m.theta_dot))
    assert (m.reach_margin < -0.02).all()
    l1, l2, l3 = arm.lengths
    E, n, _, ph = arms.palm_frame(m.theta.T, arm.as_dict())
    W = np.column_stack(E) - l3 * np.column_stack(n)
    np.testing.assert_allclose(np.linalg.norm(W, axis=1), l1 + l2 - 1e-9, atol=1e-12)
    (P, _, _), (d, _, _) = reach.contact_point_rates(DISC, pose, phi)
    Ew = P - d[:, None] * np.column_stack([-np.sin(phi[0]), np.cos(phi[0])]) - l3 * np.column_stack(n)
    # the wrist wanted lies on the same ray from the base, further out by -margin
    np.testing.assert_allclose(np.linalg.norm(Ew, axis=1) - np.linalg.norm(W, axis=1),
                               -m.reach_margin - 1e-9, atol=1e-12)
    np.testing.assert_allclose(Ew[:, 0] * W[:, 1] - Ew[:, 1] * W[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(ph, phi[0], atol=1e-12)


def test_folded_elbow_takes_least_squares_rates():
    """l1 = l2 and the wrist on the base: det J = l1 l2 sin(theta_2) ~ 0 (elbow folded),
    where the rates are the minimum-norm least-squares solution of J theta' = (E', phi')."""
    arm = arms.robot1()
    l3 = arm.lengths[2]
    n = 3
    pose = (np.tile([l3 + DISC.radius, 0.0, 0.0], (n, 1)), np.tile([0.02, 0.01, 0.0], (n, 1)),
            np.zeros((n, 3)))
    phi = (np.zeros(n), np.full(n, 0.05), np.zeros(n))
    m = reach.arm_motion(DISC, arm, -1, G, pose, phi, np.tile([1.0, 0.0], (n, 1)))
    cols = arms.palm_jacobian_columns(m.theta[0], arm.as_dict())
    J = np.array(cols).T
    assert abs(np.linalg.det(J)) < 1e-9  # the singular branch
    (_, Pd, _), (d, dd, _) = reach.contact_point_rates(DISC, pose, phi)
    t = np.array([0.0, 1.0])
    Ed = Pd[0] - dd[0] * t + d[0] * phi[1][0] * np.array([1.0, 0.0])
    rhs = np.r_[Ed, phi[1][0]]
    np.testing.assert_allclose(m.theta_dot[0], np.linalg.pinv(J, rcond=1e-12) @ rhs, atol=1e-9)
    assert np.abs(m.theta_dot[0]).max() > 1e-3
    np.testing.assert_allclose(J.T @ (J @ m.theta_dot[0] - rhs), 0.0, atol=1e-9)  # normal equations


def _seg_dist(p, a, b):
    """Distance from points p (K, 2) to the segment ab, by hand."""
    ab = b - a
    s = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - a - s[..., None] * ab, axis=-1), s


def _pt(pts, j, i):
    """Joint j of sample i as a 2-vector (the base is a pair of floats)."""
    return np.array([np.broadcast_to(pts[j][0], (2,))[i], np.broadcast_to(pts[j][1], (2,))[i]])


def test_segment_distance_and_disc_clearance_by_hand():
    a, b = np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]])
    for p, want, s in (([0.5, 0.3], 0.3, 0.5), ([-0.3, 0.4], 0.5, 0.0), ([1.6, -0.8], 1.0, 1.0)):
        dist, par = reach._segment_distance(np.array([p]), a, b)
        assert dist[0] == pytest.approx(want) and par[0] == pytest.approx(s)
    dist, par = reach._segment_distance(np.array([[3.0, 4.0]]), a, a)  # a point segment
    assert dist[0] == pytest.approx(5.0) and par[0] == 0.0
    arm = arms.robot1().as_dict()
    theta = np.array([[1.2, 0.9], [-1.1, -1.4], [0.5, 0.6]])  # two samples
    centre = np.array([[0.15, 0.25], [0.0, 0.3]])
    pts = arms.joint_points(theta, arm)
    want = [min(_seg_dist(centre[i][None], _pt(pts, j, i), _pt(pts, j + 1, i))[0][0]
                for j in range(2)) - 0.05 for i in range(2)]
    np.testing.assert_allclose(reach.disc_clearance(theta, arm, centre, 0.05), want, rtol=1e-13)
    pose = np.column_stack([centre, [0.3, -0.2]])
    np.testing.assert_allclose(reach.link_clearance(Circle(0.05), theta, arm, pose), want, rtol=1e-13)
    assert reach._det3((1.0, 2.0, 0.5), (0.0, 1.0, 3.0), (4.0, -1.0, 2.0)) == pytest.approx(
        np.linalg.det([[1.0, 0.0, 4.0], [2.0, 1.0, -1.0], [0.5, 3.0, 2.0]]))
    np.testing.assert_array_equal(reach._cols((1.0, np.array([2.0, 3.0])), 2), [[1, 2], [1, 3]])


def test_ellipse_link_clearance_against_a_dense_boundary():
    """A turned ellipse clear of link 2: the gap to 4096 boundary points. Then link 2
    crossing it: minus the depth of the link's point nearest the centre (its distance to
    4096 boundary points), as for a disc; an ellipse of equal axes gives the disc's."""
    arm = arms.robot1().as_dict()
    theta = np.array([[1.0, 1.0], [-1.2, -1.2], [0.3, 0.3]])
    pts = arms.joint_points(theta, arm)
    A2, A3 = _pt(pts, 1, 0), _pt(pts, 2, 0)
    mid = 0.5 * (A2 + A3)
    away = np.array([-(A3 - A2)[1], (A3 - A2)[0]]) / np.linalg.norm(A3 - A2)
    centre = np.array([mid + 0.12 * away, mid + 0.03 * away])  # clear, then crossed by link 2
    po = np.array([0.4, -0.7])
    got = reach.link_clearance(ELLIPSE, theta, arm, np.column_stack([centre, po]))
    psi = np.linspace(0.0, 2 * np.pi, 4096, endpoint=False)
    bnd = centre[0] + _rot(ELLIPSE.boundary(psi), np.full(len(psi), po[0]))
    gap = min(_seg_dist(bnd, _pt(pts, j, 0), _pt(pts, j + 1, 0))[0].min() for j in range(2))
    assert got[0] == pytest.approx(gap, abs=2e-5)  # 256 points: sagitta 8e-6 m
    assert got[0] > 0.01
    a2, a3 = _pt(pts, 1, 0), _pt(pts, 2, 0)  # link 2 crosses; the centre is nearest to it
    s = np.clip((centre[1] - a2) @ (a3 - a2) / ((a3 - a2) @ (a3 - a2)), 0.0, 1.0)
    near = a2 + s * (a3 - a2)
    bnd = centre[1] + _rot(ELLIPSE.boundary(psi), np.full(len(psi), po[1]))
    depth = np.linalg.norm(bnd - near, axis=1).min()
    assert depth > 0.03  # a deep overlap, not the spacing of the boundary samples
    assert got[1] == pytest.approx(-depth, abs=5e-5)
    disc = reach.link_clearance(Circle(0.06), theta, arm, np.column_stack([centre, po]))
    round_ellipse = reach.link_clearance(Ellipse(0.06, 0.06), theta, arm,
                                         np.column_stack([centre, po]))
    np.testing.assert_allclose(round_ellipse, disc, atol=5e-6)
    assert disc[1] < -0.02


def _motions(n, **bad):
    """ArmMotion columns of n samples, all within limits, then the violations in ``bad``."""
    base = {"theta": np.zeros((n, 3)), "theta_dot": np.zeros((n, 3)),
            "theta_ddot": np.zeros((n, 3)), "tau": np.zeros((n, 3)),
            "reach_margin": np.full(n, 0.1), "link_clearance": np.full(n, 0.1)}
    base.update(bad)
    return reach.ArmMotion(**base)


def test_arm_checks_pick_the_first_violation_in_order():
    n = 6
    t = np.arange(n) * 0.5
    robots = RobotsModel()
    lim = {"joint_limits": [[-1.0, 1.0]] * 3, "torque_limits": [2.0, 2.0, 2.0]}
    robots = RobotsModel(arm1=robots.arm1.model_copy(update=lim),
                         arm2=robots.arm2.model_copy(update=lim))
    theta = np.zeros((n, 3))
    theta[2, 1] = 1.3  # arm 1, joint 2, 0.3 rad over
    theta[4, 2] = -1.25  # arm 1, joint 3, 0.25 rad under
    tau = np.zeros((n, 3))
    tau[4, 0] = -2.5  # arm 1 torque, hidden at sample 4 by its joint limit
    tau[5, 2] = 2.75  # arm 1, joint 3
    reach1 = np.array([0.1, 0.1, 0.1, -0.02, 0.1, 0.1])
    clear2 = np.array([0.1, -0.004, 0.1, 0.1, 0.1, -0.01])  # arm 2 collides at 1 and 5
    m1 = _motions(n, theta=theta, tau=tau, reach_margin=reach1)
    m2 = _motions(n, link_clearance=clear2)
    status, first = reach.arm_checks([m1, m2], robots, t)
    assert status.tolist() == ["", "collision", "joint_limit", "unreachable", "joint_limit",
                               "torque_limit"]
    assert first[:4] == (1, 1, "arm 2 link clearance", pytest.approx(0.004))
    assert first[4] == ("arm 2 hits the object at t = 0.5 s (sample 1): links 1-2 overlap it "
                        "by 0.004 m")
    # without arm 2's collision the earliest is arm 1's joint limit at sample 2
    status, first = reach.arm_checks([m1, _motions(n)], robots, t)
    assert first[:4] == (2, 0, "arm 1 joint limit", pytest.approx(0.3))
    assert first[4] == "arm 1 joint 2 leaves its limits by 0.3 rad at t = 1 s (sample 2)"
    only_torque = _motions(n, tau=tau)
    status, first = reach.arm_checks([_motions(n), only_torque], robots, t)
    assert status.tolist() == ["", "", "", "", "torque_limit", "torque_limit"]
    assert first[:4] == (4, 1, "arm 2 torque limit", pytest.approx(0.5))
    assert first[4] == ("arm 2 joint 1 needs -2.5 N m, 0.5 N m over its limit, at t = 2 s "
                        "(sample 4)")
    status, first = reach.arm_checks([_motions(n, reach_margin=reach1), _motions(n)], robots, t)
    assert first[4] == ("arm 1 out of reach at t = 1.5 s (sample 3): its wrist is 0.02 m "
                        "beyond the reachable annulus")
    status, first = reach.arm_checks([_motions(n), _motions(n)], RobotsModel(), t)
    assert first is None and status.tolist() == [""] * n


@pytest.mark.parametrize("psi0", [0.3, 2.0, 4.5])  # the boundary's every sector is sampled
def test_ellipse_link_clearance_is_the_gap_to_its_support_point(psi0):
    """Link 2 parallel to the supporting line of the ellipse at body angle psi0, 5 mm out:
    the clearance is 5 mm (the support point h(psi0) u(psi0) is the nearest boundary point)."""
    arm = arms.robot1().as_dict()
    theta = np.array([[1.0], [-1.2], [0.3]])
    pts = arms.joint_points(theta, arm)
    a2, a3 = _pt(pts, 1, 0), _pt(pts, 2, 0)
    t = (a3 - a2) / np.linalg.norm(a3 - a2)
    u = np.array([-t[1], t[0]])  # the link's normal, towards the side away from link 1
    if (_pt(pts, 0, 0) - a2) @ u > 0:
        u = -u
    po = np.arctan2(u[1], u[0]) - psi0  # so that u is the body direction psi0
    h = float(ELLIPSE.h(np.array([psi0]))[0])
    centre = 0.5 * (a2 + a3) - u * (h + 0.005)  # the link's middle 5 mm beyond the support point
    got = reach.link_clearance(ELLIPSE, theta, arm, np.array([[*centre, po]]))
    assert got[0] == pytest.approx(0.005, abs=2e-5)


def test_a_wrist_inside_the_inner_circle_is_taken_out_to_it_and_flagged():
    """Links of 0.25 and 0.15 m reach no closer to the base than 0.10 m. A disc placed so
    that the wrist W = E - l3 n would sit 0.05 m from the base (palm facing +x, d = 0):
    margin 0.05 - 0.10 = -0.05 m (the inner edge of the annulus, by hand), and the wrist
    used is on the same ray at 0.10 m + 1e-9, with finite joint angles."""
    arm = arms.ArmParams(base=(0.0, 0.0), lengths=(0.25, 0.15, 0.093))
    n, R, l3 = 3, DISC.radius, 0.093
    pose = (np.tile([0.05 + R + l3, 0.0, 0.0], (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)))
    phi = (np.zeros(n), np.zeros(n), np.zeros(n))
    m = reach.arm_motion(DISC, arm, -1, G, pose, phi, np.tile([1.0, 0.0], (n, 1)))
    np.testing.assert_allclose(m.reach_margin, -0.05, atol=1e-12)
    assert np.all(np.isfinite(m.theta))
    E, nn, _, ph = arms.palm_frame(m.theta.T, arm.as_dict())
    W = np.column_stack(E) - l3 * np.column_stack(nn)
    np.testing.assert_allclose(W, np.tile([0.10 + 1e-9, 0.0], (n, 1)), atol=1e-12)
    np.testing.assert_allclose(ph, 0.0, atol=1e-12)


def test_arm_checks_report_the_reach_first_when_violations_coincide():
    """Arm 1 out of reach and hitting the object at the same first sample: the sample's code
    and the first violation are both the reach (the order unreachable > collision), not
    whichever name sorts first."""
    n = 3
    m1 = _motions(n, reach_margin=np.array([-0.02, 0.1, 0.1]),
                  link_clearance=np.array([-0.01, 0.1, 0.1]))
    status, first = reach.arm_checks([m1, _motions(n)], RobotsModel(), np.arange(n) * 0.5)
    assert status.tolist() == ["unreachable", "", ""]
    assert first[:4] == (0, 0, "arm 1 reach", pytest.approx(0.02))
