"""The planar 3-R arms (planner/arms.py): Table 1, kinematics, Newton-Euler Eq. (5).

Written against the mutants that survived `make mutate`. The dynamics are checked against
an independent formulation, Lagrange's equations with the mass matrix built from
finite-difference Jacobians of the link centres of mass; the kinematics against hand
values, finite differences and the inverse map.
"""

import numpy as np
import pytest

from planner import arms

ARM1, ARM2 = arms.robot1(), arms.robot2()
G = np.array([0.0, -9.81])


def test_table1_numbers_and_their_derived_torques():
    # built here, not from the module-level copies: a mutant of robot1/robot2 runs in a fork
    # of a process that imported this file, so it only shows in a call made by the test
    ARM1, ARM2 = arms.robot1(), arms.robot2()
    np.testing.assert_allclose(ARM1.friction_torque, [116 / 103, 95 / 140, 160 / 1633])
    np.testing.assert_allclose(ARM2.friction_torque, [116 / 138, 100 / 210, 105 / 980])
    np.testing.assert_allclose(ARM1.torque_resolution, [1 / 103, 1 / 140, 1 / 1633])
    assert ARM1.vector() == [0.0, 0.0, 0.203, 0.203, 0.093, 2.4, 1.1, 0.54,
                             0.030, 0.060, 0.054, 0.145, 0.052, 0.00727]
    assert ARM2.vector()[:2] == [0.4, 0.0] and ARM2.vector()[4] == 0.063
    d = ARM2.as_dict()
    assert (d["base"], d["l"], d["m"], d["c"], d["I"]) == (
        (0.4, 0.0), (0.203, 0.203, 0.063), (2.4, 1.1, 0.2), (0.030, 0.060, 0.012),
        (0.145, 0.052, 0.00527))
    s = ARM1.scaled(mass=2.0, com=(1.0, 0.5, 1.0), inertia=3.0)
    np.testing.assert_allclose(s.masses, [4.8, 2.2, 1.08])
    np.testing.assert_allclose(s.com, [0.030, 0.030, 0.054])
    np.testing.assert_allclose(s.inertia, [0.435, 0.156, 0.02181])
    assert s.lengths == ARM1.lengths and s.base == ARM1.base
    assert ARM2.scaled() == ARM2  # the defaults scale nothing
    assert arms.DEFAULT_ELBOWS == (-1, 1)


def test_forward_kinematics_by_hand():
    theta = [0.3, -0.5, 1.1]
    assert arms.link_angles(theta) == pytest.approx([0.3, -0.2, 0.9])
    a = ARM2.as_dict()
    pts = arms.joint_points(theta, a)
    l1, l2, l3 = a["l"]
    x = [0.4, 0.4 + l1 * np.cos(0.3)]
    y = [0.0, l1 * np.sin(0.3)]
    x.append(x[-1] + l2 * np.cos(-0.2))
    y.append(y[-1] + l2 * np.sin(-0.2))
    x.append(x[-1] + l3 * np.cos(0.9))
    y.append(y[-1] + l3 * np.sin(0.9))
    np.testing.assert_allclose(np.array(pts), np.column_stack([x, y]), atol=1e-15)
    E, n, t, phi = arms.palm_frame(theta, a)
    np.testing.assert_allclose(E, [x[3], y[3]])
    np.testing.assert_allclose(n, [np.cos(0.9), np.sin(0.9)])
    np.testing.assert_allclose(t, [-np.sin(0.9), np.cos(0.9)])
    assert phi == pytest.approx(0.9)
    coms, ang = arms.link_coms(theta, a)
    for j in range(3):
        np.testing.assert_allclose(coms[j], np.array(pts[j]) + a["c"][j] * np.array(
            [np.cos(ang[j]), np.sin(ang[j])]), atol=1e-15)


def _palm(theta, a):
    E, _, _, phi = arms.palm_frame(theta, a)
    return np.array([E[0], E[1], phi])


def test_palm_jacobian_and_acceleration_bias_against_finite_differences():
    a = ARM1.as_dict()
    theta, qd = np.array([0.7, -1.2, 0.4]), np.array([0.9, -0.4, 1.3])
    h = 1e-6
    J = np.column_stack([(_palm(theta + h * np.eye(3)[k], a) - _palm(theta - h * np.eye(3)[k], a))
                         / (2 * h) for k in range(3)])
    np.testing.assert_allclose(np.array(arms.palm_jacobian_columns(theta, a)).T, J, atol=1e-8)

    def Jq(th):
        return np.array(arms.palm_jacobian_columns(th, a)).T

    # d/dt (J theta_dot) with theta'' = 0 along theta(t) = theta + t theta_dot
    bias = (Jq(theta + h * qd) @ qd - Jq(theta - h * qd) @ qd) / (2 * h)
    np.testing.assert_allclose(arms.palm_acceleration_bias(theta, qd, a), bias, atol=1e-7)


@pytest.mark.parametrize("branch", [-1, 1])
def test_inverse_kinematics_inverts_the_forward_map(branch):
    for arm in (ARM1, ARM2):
        a = arm.as_dict()
        theta = np.array([1.0, branch * 0.8, -0.6])
        E, _, _, phi = arms.palm_frame(theta, a)
        sol, c2 = arms.inverse_kinematics(E, phi, a, branch)
        np.testing.assert_allclose(sol, theta, atol=1e-12)
        assert c2 == pytest.approx(np.cos(0.8))
    # Table 1 has l_1 = l_2 and bases on y = 0: an arm without either symmetry
    odd = arms.ArmParams(base=(0.1, 0.2), lengths=(0.25, 0.18, 0.07)).as_dict()
    theta = np.array([0.5, branch * 1.1, 0.3])
    E, _, _, phi = arms.palm_frame(theta, odd)
    np.testing.assert_allclose(arms.inverse_kinematics(E, phi, odd, branch)[0], theta, atol=1e-12)
    _, c2 = arms.inverse_kinematics((0.9, 0.0), 0.0, ARM1.as_dict(), 1)
    assert c2 > 1  # out of reach shows in cos theta_2


def _mass_matrix(theta, a):
    """M(q) = sum_j m_j J_cj' J_cj + I_j w_j w_j', J_cj by central differences."""
    h = 1e-6
    M = np.zeros((3, 3))
    for j in range(3):
        Jc = np.column_stack([
            (np.array(arms.link_coms(theta + h * np.eye(3)[k], a)[0][j])
             - np.array(arms.link_coms(theta - h * np.eye(3)[k], a)[0][j])) / (2 * h)
            for k in range(3)])
        w = np.array([1.0 if k <= j else 0.0 for k in range(3)])
        M += a["m"][j] * Jc.T @ Jc + a["I"][j] * np.outer(w, w)
    return M


def _lagrange_torques(theta, qd, qdd, a, g):
    """tau = M qdd + (dM/dt) qd - 1/2 qd' (dM/dq) qd + dV/dq, all by finite differences."""
    h = 1e-5
    M = _mass_matrix(theta, a)
    dM = [(_mass_matrix(theta + h * np.eye(3)[k], a) - _mass_matrix(theta - h * np.eye(3)[k], a))
          / (2 * h) for k in range(3)]
    Mdot = sum(dM[k] * qd[k] for k in range(3))

    def V(th):
        return -sum(a["m"][j] * np.dot(g, arms.link_coms(th, a)[0][j]) for j in range(3))

    dV = np.array([(V(theta + h * np.eye(3)[k]) - V(theta - h * np.eye(3)[k])) / (2 * h)
                   for k in range(3)])
    return M @ qdd + Mdot @ qd - 0.5 * np.array([qd @ dM[k] @ qd for k in range(3)]) + dV


@pytest.mark.parametrize("arm", [ARM1, ARM2], ids=["robot1", "robot2"])
def test_newton_euler_eq5_equals_lagrange_equations(arm):
    a = arm.as_dict()
    rng = np.random.default_rng(5)
    for _ in range(3):
        theta, qd, qdd = rng.uniform(-1.5, 1.5, 3), rng.normal(size=3), rng.normal(size=3)
        tau = np.array(arms.inverse_dynamics(theta, qd, qdd, a, G))
        np.testing.assert_allclose(tau, _lagrange_torques(theta, qd, qdd, a, G), atol=1e-5)  # FD


def test_palm_force_enters_as_the_jacobian_transpose_at_the_contact_point():
    """Static, weightless: tau_k = (P - A_k) x f for every joint k (J_P' f of Eq. (5))."""
    a = ARM2.as_dict()
    theta, f, zero = np.array([0.4, 0.9, -0.7]), np.array([3.0, -2.0]), np.zeros(3)
    pts = arms.joint_points(theta, a)
    for P in (None, (pts[3][0] + 0.01, pts[3][1] - 0.02)):
        Q = np.array(pts[3] if P is None else P)
        tau = arms.inverse_dynamics(theta, zero, zero, a, (0.0, 0.0), force=tuple(f), point=P)
        r = [Q - np.array(pts[k]) for k in range(3)]
        expected = [r[k][0] * f[1] - r[k][1] * f[0] for k in range(3)]
        np.testing.assert_allclose(tau, expected, atol=1e-14)
