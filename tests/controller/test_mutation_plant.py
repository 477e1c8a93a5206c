"""The plant's physics against formulas written here (issue 8, item 7: mutation survivors).

Each test checks one law the plant must obey, with its reference computed in this file
from Table 1 and the paper (or from the planner's numpy shapes), never from the
controller's own model code:

* the rolling constraints and the contact geometry, Sections 2.1-2.3, off the manifold;
* the KKT solve: Baumgarte-stabilised constraint accelerations, Newton for the ball
  with an external wrench (Eq. (6)) and Eq. (5) for each arm with Coulomb friction;
* energy: kinetic plus potential equal an independent sum, and constant for the
  unforced plant under gravity;
* the projection: back onto C(q) = 0, the minimal and the mass-weighted corrections;
* the RK4 step against an accurate integration with a time-varying wrench;
* the unilateral checks of Eqs. (15)-(16) and the palm edge, at their boundaries;
* arm geometry (palm points, link clearance) and the parameter vector.
"""

from __future__ import annotations

import numpy as np
import pytest
from ctrl_helpers import BRANCHES, random_task_point
from scipy.integrate import solve_ivp

from controller.arms import Ball, System, link_clearance, link_clearances, points_numeric
from controller.contact import rolling_constants
from controller.plant import ContactState, Plant
from controller.task_space import TaskSpaceModel
from planner.shapes import Circle, Ellipse

ELLIPSE = Ellipse(0.13, 0.09)


# ------------------------------------------------------------ independent references
def _fk(th, arm):
    """Joints A_1..A_3, palm centre E, link COMs and the absolute link angles (Table 1)."""
    a = np.cumsum(th)
    u = [np.array([np.cos(x), np.sin(x)]) for x in a]
    pts = [np.asarray(arm.base, float)]
    for j in range(3):
        pts.append(pts[-1] + arm.lengths[j] * u[j])
    coms = [pts[j] + arm.com[j] * u[j] for j in range(3)]
    return pts, coms, a


def _arm_D(th, arm):
    """Joint-space inertia from the link Jacobians: sum m J_v'J_v + I J_w'J_w."""
    pts, coms, _ = _fk(th, arm)
    D = np.zeros((3, 3))
    for j in range(3):
        Jv, Jw = np.zeros((2, 3)), np.zeros(3)
        for k in range(j + 1):
            r = coms[j] - pts[k]
            Jv[:, k] = [-r[1], r[0]]
            Jw[k] = 1.0
        D += arm.masses[j] * Jv.T @ Jv + arm.inertia[j] * np.outer(Jw, Jw)
    return D


def _arm_b(th, thd, arm, g, h=1e-6):
    """Coriolis/centrifugal (Christoffel symbols of D by central differences) + gravity."""
    dD = [(_arm_D(th + h * e, arm) - _arm_D(th - h * e, arm)) / (2 * h) for e in np.eye(3)]
    c = np.einsum("kij,j,k->i", np.array(dD), thd, thd)
    c -= 0.5 * np.array([thd @ dD[i] @ thd for i in range(3)])
    grav = np.array([(_arm_V(th + h * e, arm, g) - _arm_V(th - h * e, arm, g)) / (2 * h)
                     for e in np.eye(3)])
    return c + grav


def _arm_V(th, arm, g):
    return -sum(arm.masses[j] * np.dot(g, _fk(th, arm)[1][j]) for j in range(3))


def _mass_matrix(q, system):
    M = np.zeros((9, 9))
    M[0:3, 0:3] = _arm_D(q[0:3], system.arm1)
    M[3:6, 3:6] = _arm_D(q[3:6], system.arm2)
    M[6:9, 6:9] = np.diag([system.ball.mass, system.ball.mass, system.ball.I])
    return M


def _energy(q, qd, system):
    g = np.asarray(system.gravity)
    V = _arm_V(q[0:3], system.arm1, g) + _arm_V(q[3:6], system.arm2, g)
    V -= system.ball.mass * np.dot(g, q[6:8])
    return 0.5 * qd @ _mass_matrix(q, system) @ qd + V


def _palm(th, arm):
    pts, _, a = _fk(th, arm)
    n = np.array([np.cos(a[2]), np.sin(a[2])])
    return pts[3], n, np.array([-n[1], n[0]]), a[2]


def _on_manifold(system, seed, speed=1.0):
    zeta, zd, tau, c = random_task_point(np.random.default_rng(seed))
    T = TaskSpaceModel(system, c, BRANCHES).terms(zeta, speed * zd)
    return T.q, T.q_dot, tau, c


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


# ------------------------------------------------------------------------ the tests
@pytest.mark.parametrize("shape", [None, ELLIPSE], ids=["disc", "ellipse"])
def test_rolling_constraints_and_contact_geometry_off_the_manifold(shape):
    """C_n,i = n_i.(r_O - E_i) - h(psi_i), C_t,i = t_i.(r_O - E_i) + int_pi^psi_i h - c_i,
    P_i = r_O - h n_i - h' t_i, d_i = t_i.(r_O - E_i) - h', f_i = f_n n_i + f_t t_i."""
    system = System() if shape is None else System(ball=Ball(radius=shape.mean_radius,
                                                             shape=shape))
    body = Circle(system.ball.radius) if shape is None else shape
    rng = np.random.default_rng(5)
    q0, qd, tau, c = _on_manifold(system, 11)
    q = q0 + rng.normal(size=9) * 3e-3  # off the manifold: every term of C matters
    plant = Plant(system, c)
    _, cs = plant.contact(q, qd, tau)
    C = plant.residual(q)
    r, po = q[6:8], q[8]
    for i, arm in enumerate((system.arm1, system.arm2)):
        E, n, t, phi = _palm(q[3 * i:3 * i + 3], arm)
        psi = phi - po + np.pi
        h, dh = float(body.h(psi)), float(body.h(psi, 1))
        rolled = float(body.rolling_terms(phi - po)[2])
        if shape is None:
            assert rolled == pytest.approx(system.ball.radius * (phi - po), abs=1e-15)
        assert C[2 * i] == pytest.approx(n @ (r - E) - h, abs=1e-13)
        assert C[2 * i + 1] == pytest.approx(t @ (r - E) + rolled - c[i], abs=1e-13)
        P, ni, f = (cs.P1, cs.n1, cs.f1) if i == 0 else (cs.P2, cs.n2, cs.f2)
        np.testing.assert_allclose(ni, n, atol=1e-14)
        np.testing.assert_allclose(P, r - h * n - dh * t, atol=1e-13)
        assert cs.d[i] == pytest.approx(t @ (r - E) - dh, abs=1e-13)
        assert cs.normal[i] == pytest.approx(f @ n, abs=1e-10)
        assert cs.tangential[i] == pytest.approx(f @ t, abs=1e-10)


def test_rolling_constants_put_the_contacts_at_the_palm_centres():
    """c_i of rolling_constants gives d_i = 0 at that pose: disc c_i = R (phi_i - phi_O)."""
    zeta = np.array([0.21, 0.29, 0.3, 0.35, 2.8])
    np.testing.assert_allclose(rolling_constants(Circle(0.11), zeta),
                               0.11 * (zeta[3:5] - zeta[2]), atol=1e-15)
    system = System(ball=Ball(radius=ELLIPSE.mean_radius, shape=ELLIPSE))
    c = rolling_constants(ELLIPSE, zeta)
    q = TaskSpaceModel(system, c, BRANCHES).q(zeta)
    _, cs = Plant(system, c).contact(q, np.zeros(9), np.zeros(6))
    np.testing.assert_allclose(cs.d, 0.0, atol=1e-13)
    np.testing.assert_allclose(Plant(system, c).residual(q), 0.0, atol=1e-14)


def test_kkt_accelerations_obey_baumgarte_newton_and_eq5_with_friction():
    """Off the manifold with rate a: A q'' + A' q' = -2 a A q' - a^2 C. On it, with a wrench
    W and joint Coulomb friction: m r'' = f1 + f2 + m g + w_f, I phi'' = sum (P - r) x f + w_m,
    D theta'' + b = tau - F tanh(theta'/eps) - J_P' f for each arm."""
    system = System(ball=Ball(radius=0.1, mass=0.6, inertia=0.004, mu=0.5),
                    gravity=(0.7, -9.6))
    q, qd, tau, c = _on_manifold(system, 3)
    rng = np.random.default_rng(8)
    # Baumgarte, off the manifold and off A q' = 0
    a = 7.0
    plant = Plant(system, c, baumgarte=a)
    qo, qdo = q + rng.normal(size=9) * 1e-3, qd + rng.normal(size=9) * 0.1
    qdd = plant.accelerations(qo, qdo, tau)[0]
    A = plant.constraint_jacobian(qo)
    eps = 1e-5
    Adot_qd = (plant.constraint_jacobian(qo + eps * qdo)
               - plant.constraint_jacobian(qo - eps * qdo)) / (2 * eps) @ qdo
    C = plant.residual(qo)
    assert np.abs(C).max() > 1e-4 and np.abs(A @ qdo).max() > 1e-2
    np.testing.assert_allclose(A @ qdd + Adot_qd, -2 * a * (A @ qdo) - a**2 * C, atol=1e-7)
    # Newton-Euler with wrench and friction, on the manifold
    w = np.array([0.8, -0.3, 0.02])
    F = np.array([0.3, 0.2, 0.1, 0.25, 0.15, 0.05])
    eps_f = 0.5
    plant = Plant(system, c, coulomb=F, eps=eps_f, wrench=w)
    qdd, cs = plant.contact(q, qd, tau)
    b, g = system.ball, np.asarray(system.gravity)
    np.testing.assert_allclose(b.mass * qdd[6:8], cs.f1 + cs.f2 + b.mass * g + w[:2], atol=1e-9)
    moment = _cross(cs.P1 - q[6:8], cs.f1) + _cross(cs.P2 - q[6:8], cs.f2) + w[2]
    assert b.I * qdd[8] == pytest.approx(moment, abs=1e-9)
    friction = -F * np.tanh(qd[:6] / eps_f)
    np.testing.assert_allclose(plant.friction_torque(qd), friction, atol=1e-15)
    for i, (arm, f, P) in enumerate(((system.arm1, cs.f1, cs.P1), (system.arm2, cs.f2, cs.P2))):
        th, thd = q[3 * i:3 * i + 3], qd[3 * i:3 * i + 3]
        pts = _fk(th, arm)[0]
        J = np.column_stack([[-(P - pts[k])[1], (P - pts[k])[0]] for k in range(3)])
        lhs = _arm_D(th, arm) @ qdd[3 * i:3 * i + 3] + _arm_b(th, thd, arm, g)
        rhs = tau[3 * i:3 * i + 3] + friction[3 * i:3 * i + 3] - J.T @ f
        assert np.abs(lhs - rhs).max() < 1e-5


def test_energy_is_the_independent_sum_and_constant_for_the_unforced_plant():
    """T + V of the plant equals 1/2 q' M q' + V from Table 1 here; with tau = 0 and gravity
    on, it stays constant over 0.3 s of RK4 at 1 kHz (1e-8 relative of the kinetic energy)."""
    system = System(gravity=(0.4, -9.81))
    q, qd, _, c = _on_manifold(system, 4, speed=0.5)
    plant = Plant(system, c)
    assert plant.energy(q, qd) == pytest.approx(_energy(q, qd, system), abs=1e-10)
    E0, T0 = plant.energy(q, qd), 0.5 * qd @ _mass_matrix(q, system) @ qd
    worst = 0.0
    for k in range(300):
        q, qd, _, _ = plant.advance(k * 1e-3, q, qd, np.zeros(6), 1e-3)
        worst = max(worst, abs(_energy(q, qd, system) - E0))
    moved = 0.5 * qd @ _mass_matrix(q, system) @ qd
    assert moved > 10 * T0  # gravity really did work on the chain
    assert worst < 1e-8 * moved
    assert plant.energy(q, qd) == pytest.approx(_energy(q, qd, system), abs=1e-10)


def test_projection_is_minimal_in_q_mass_weighted_in_q_dot_and_logs_the_defect():
    """After project: C(q) = 0 and A q' = 0; the q correction is normal to the manifold
    (first order), the q' correction M-orthogonal to every admissible velocity."""
    system = System()
    q, qd, _, c = _on_manifold(system, 6)
    rng = np.random.default_rng(9)
    plant = Plant(system, c)
    A = plant.constraint_jacobian(q)
    N = np.linalg.svd(A)[2][4:].T  # admissible velocities: A N = 0 (5 columns)
    # q' alone off A q' = 0: the correction is M-orthogonal to every admissible velocity
    qdo = qd + rng.normal(size=9) * 1e-2
    q1, qd1 = plant.project(q, qdo)
    assert np.abs(A @ qd1).max() < 1e-12 and np.abs(q1 - q).max() < 1e-15
    assert np.abs(N.T @ _mass_matrix(q, system) @ (qd1 - qdo)).max() < 1e-13
    assert np.abs(qd1 - qdo).max() > 1e-3
    # q off C(q) = 0: back onto it, the correction normal to the manifold (first order)
    qo = q + rng.normal(size=9) * 1e-5
    defect = np.abs(plant.residual(qo)).max()
    q2, qd2 = plant.project(qo, qd)
    assert np.abs(plant.residual(q2)).max() < 1e-14
    assert np.abs(plant.constraint_jacobian(q2) @ qd2).max() < 1e-12
    assert np.abs(N.T @ (q2 - qo)).max() < 1e-9
    assert plant.max_step_defect == pytest.approx(defect, rel=1e-12)
    assert plant.max_drift < 1e-13


def test_rk4_step_agrees_with_an_accurate_integration_under_a_varying_wrench():
    """advance(t0, dt = 10 ms, 5 substeps) against DOP853 at 1e-12 (the same accelerations,
    a wrench that changes fast, so the substep times matter); q' and the start values too."""
    system = System()
    q, qd, tau, c = _on_manifold(system, 2)

    def wrench(t):
        return np.array([3.0 * np.sin(40 * t), -2.0 * np.cos(30 * t), 0.05 * np.sin(50 * t)])

    plant = Plant(system, c, wrench=wrench)
    t0, dt = 0.1, 0.01
    q1, qd1, qdd0, cs0 = plant.advance(t0, q, qd, tau, dt, substeps=5)

    def rhs(t, y):
        return np.r_[y[9:], plant.accelerations(y[:9], y[9:], tau, t)[0]]

    ref = solve_ivp(rhs, (t0, t0 + dt), np.r_[q, qd], method="DOP853", rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(q1, ref.y[:9, -1], atol=1e-10)
    np.testing.assert_allclose(qd1, ref.y[9:, -1], atol=1e-8)
    qdd_start, cs_start = plant.contact(q, qd, tau, t0)
    np.testing.assert_allclose(qdd0, qdd_start, atol=1e-14)
    np.testing.assert_allclose(cs0.f1, cs_start.f1, atol=1e-12)
    from controller.plant import PlantState

    s = plant.step(PlantState(t0, q, qd), tau, dt, substeps=5)
    assert s.t == pytest.approx(t0 + dt, abs=1e-15)
    np.testing.assert_allclose(s.q, q1, atol=1e-15)
    np.testing.assert_allclose(s.q_ddot, qdd_start, atol=1e-14)


def _cs(fn, ft, d):
    z = np.zeros(2)
    return ContactState(z, z, np.asarray(fn, float), np.asarray(ft, float), z, z, z, z,
                        np.asarray(d, float))


def test_unilateral_checks_eqs_15_16_and_the_palm_edge_at_their_boundaries():
    """f.n >= 0 (Eq. (15)) and |f_t| <= mu f_n (Eq. (16)) are closed: equality is no event.
    Events open, record their worst value and end time, close and open again."""
    plant = Plant(System(), np.zeros(2))  # mu = 0.5, palm half-length 0.075 m
    half = 0.075
    plant.check(0.000, _cs([2.0, 3.0], [1.0, -1.5], [0.075, -0.075]), half)  # all on the edge
    assert plant.events.events == []
    touching = Plant(System(), np.zeros(2))
    touching.check(0.0, _cs([0.0, 1.0], [0.0, 0.0], [0.0, 0.0]), half)  # f.n = 0: no separation
    assert touching.events.count("separation") == 0
    assert touching.events.count("slip") == 0  # |f_t| = 0 <= mu f_n = 0: Eq. (16) holds
    touching.check(0.001, _cs([0.0, 1.0], [1e-9, 0.0], [0.0, 0.0]), half)  # f_t without f_n
    assert [(e.kind, e.contact, e.worst) for e in touching.events.events] == [
        ("slip", 1, np.inf)]
    many = Plant(System(), np.zeros(2))
    many.check_many(np.array([0.0, 0.001]), np.array([[0.0, 1.0], [0.0, 1.0]]),
                    np.array([[0.0, 0.0], [1e-9, 0.0]]), np.zeros((2, 2)), half)
    assert [e.as_dict() for e in many.events.events] == [
        e.as_dict() for e in touching.events.events]
    plant.check(0.001, _cs([2.0, -0.5], [-1.2, 0.0], [0.0, 0.08]), half)
    plant.check(0.002, _cs([2.0, -0.7], [1.3, 0.0], [-0.076, 0.09]), half)
    plant.check(0.003, _cs([2.0, -0.6], [0.2, 0.0], [0.0, 0.0]), half)
    plant.check(0.004, _cs([2.0, 1.0], [0.2, 0.0], [0.0, 0.0]), half)
    plant.check(0.005, _cs([2.0, -0.1], [0.2, 0.0], [0.0, 0.0]), half)
    ev = {(e.kind, e.contact, e.t_start): e for e in plant.events.events}
    slip = ev[("slip", 1, 0.001)]
    assert (slip.t_end, slip.worst) == (0.002, pytest.approx(1.3 / 2.0 - 0.5, abs=1e-15))
    sep = ev[("separation", 2, 0.001)]
    assert (sep.t_end, sep.worst) == (0.003, -0.7)
    assert ev[("separation", 2, 0.005)].worst == -0.1
    assert (ev[("palm_edge", 2, 0.001)].t_end, ev[("palm_edge", 2, 0.001)].worst) == (0.002, 0.09)
    assert ev[("palm_edge", 1, 0.002)].worst == 0.076
    assert len(plant.events.events) == 5
    assert (plant.events.count("slip"), plant.events.count("separation"),
            plant.events.count("palm_edge")) == (1, 2, 2)
    assert sep.as_dict() == {"kind": "separation", "contact": 2, "t_start": 0.001,
                             "t_end": 0.003, "worst": -0.7}


def test_contact_state_quantities_are_eqs_15_16_19():
    """Friction angle atan2(n x f, n . f), e12 = unit(P2 - P1), f_cc = min(e.f1, -e.f2)."""
    n1, n2 = np.array([0.6, 0.8]), np.array([-0.8, 0.6])
    f1, f2 = np.array([3.0, 1.0]), np.array([-2.0, -1.5])
    P1, P2 = np.array([0.1, 0.2]), np.array([0.4, 0.6])
    cs = ContactState(f1, f2, np.array([f1 @ n1, f2 @ n2]), np.zeros(2), n1, n2, P1, P2,
                      np.zeros(2))
    e = (P2 - P1) / np.linalg.norm(P2 - P1)
    np.testing.assert_allclose(cs.e12, e, atol=1e-15)
    assert cs.f_cc == pytest.approx(min(e @ f1, -e @ f2), abs=1e-14)
    ang = [np.arctan2(_cross(n, f), n @ f) for n, f in ((n1, f1), (n2, f2))]
    np.testing.assert_allclose(cs.friction_angle, ang, atol=1e-15)


def test_arm_points_and_link_clearance_from_table1():
    """Joints and palm centre by forward kinematics; clearance = distance from the ball's
    centre to links 1-2 (segments A1-A2, A2-A3) minus R, negative when they overlap."""
    system = System()
    rng = np.random.default_rng(12)

    def seg(p, a, b):
        s = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        return np.linalg.norm(p - a - s * (b - a))

    for arm in (system.arm1, system.arm2):
        thetas, centres, expect = [], [], []
        for _ in range(4):
            th = rng.uniform(-2.5, 2.5, 3)
            pts = _fk(th, arm)[0]
            np.testing.assert_allclose(points_numeric(th, arm), np.array(pts), atol=1e-14)
            for centre in (pts[1] + rng.normal(size=2) * 0.05, pts[2] + [0.3, -0.2]):
                expected = min(seg(centre, pts[0], pts[1]), seg(centre, pts[1], pts[2])) - 0.11
                assert link_clearance(th, arm, centre, 0.11) == pytest.approx(expected, abs=1e-12)
                thetas.append(th), centres.append(centre), expect.append(expected)
        # all instants at once (what the run's metrics use), against the same reference
        np.testing.assert_allclose(link_clearances(np.array(thetas), arm, np.array(centres), 0.11),
                                   expect, rtol=0, atol=1e-12)


def test_system_vector_carries_the_balls_parameters_into_the_dynamics():
    """A ball of other radius, mass, inertia and gravity: Newton and the contact geometry
    use those numbers (the parameter vector of the compiled models)."""
    ball = Ball(radius=0.09, mass=0.7, inertia=None, mu=0.6)
    assert ball.I == pytest.approx(2.0 / 3.0 * 0.7 * 0.09**2, rel=1e-15)
    assert ball.support == Circle(0.09)
    system = System(ball=ball, gravity=(0.3, -9.7))
    q, qd, tau, c = _on_manifold(system, 1)
    qdd, cs = Plant(system, c).contact(q, qd, tau)
    g = np.array([0.3, -9.7])
    np.testing.assert_allclose(0.7 * qdd[6:8], cs.f1 + cs.f2 + 0.7 * g, atol=1e-9)
    moment = _cross(cs.P1 - q[6:8], cs.f1) + _cross(cs.P2 - q[6:8], cs.f2)
    assert ball.I * qdd[8] == pytest.approx(moment, abs=1e-10)
    for P, n in ((cs.P1, cs.n1), (cs.P2, cs.n2)):
        np.testing.assert_allclose(P, q[6:8] - 0.09 * n, atol=1e-13)


# ------------------------------------------------- round 3 (every 4th mutant's survivors)
def test_check_many_finds_isolated_events_at_any_normal_force_without_warnings():
    """check_many visits only the instants where Eq. (15), Eq. (16) or the palm edge may be
    violated, and the one after each: isolated slips at f_n < 1 N (|f_t| / f_n > mu though
    |f_t| f_n < mu), closed by one instant of sticking and opened again, one at f_n > 1 N,
    a separation and an edge contact are each found, as K calls of check find them;
    f_n = 0 (touching, with or without f_t) raises no numpy warning."""
    import warnings

    n, half = 14, 0.075
    t = 1e-3 * np.arange(n)
    fn = np.full((n, 2), 4.0)
    ft = np.zeros((n, 2))
    d = np.zeros((n, 2))
    fn[2, 0], ft[2, 0] = 0.5, 0.3  # ratio 0.6 > mu = 0.5: slip
    fn[4, 0], ft[4, 0] = 0.5, -0.3  # again, after an instant of sticking: a second event
    fn[5, 1], ft[5, 1] = 3.0, -1.8  # ratio 0.6: slip
    fn[7, 1] = -0.2  # separation
    d[9, 0] = 0.08  # past the palm's edge
    fn[11, 0], ft[11, 0] = 0.0, 0.0  # touching: no event
    fn[13, 1], ft[13, 1] = 0.0, 0.1  # f_t without f_n: slip of ratio inf
    many, one = Plant(System(), np.zeros(2)), Plant(System(), np.zeros(2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        many.check_many(t, fn, ft, d, half)
    for k in range(n):
        one.check(float(t[k]), _cs(fn[k], ft[k], d[k]), half)
    got = [(e.kind, e.contact, e.t_start, e.t_end) for e in many.events.events]
    assert got == [("slip", 1, t[2], t[2]), ("slip", 1, t[4], t[4]), ("slip", 2, t[5], t[5]),
                   ("separation", 2, t[7], t[7]), ("palm_edge", 1, t[9], t[9]),
                   ("slip", 2, t[13], t[13])]
    assert [e.as_dict() for e in many.events.events] == [e.as_dict() for e in one.events.events]
    assert many.events.events[0].worst == pytest.approx(0.3 / 0.5 - 0.5, abs=1e-15)


def test_plant_without_joint_friction_adds_no_friction_torque():
    """coulomb = None: the friction torque of the six joints is zero (N m)."""
    tau_f = Plant(System(), np.zeros(2)).friction_torque(np.ones(6))
    assert tau_f.shape == (6,) and not tau_f.any()


def test_object_bias_of_eq6_without_a_wrench_is_gravity_alone():
    """h_O = -m g - W of Eq. (6); W = None means no wrench: h_O = (-m g_x, -m g_y, 0)."""
    from controller.contact import mass_and_bias

    system = System(ball=Ball(radius=0.1, mass=0.6, inertia=0.004), gravity=(0.7, -9.6))
    q = np.r_[0.3, -0.4, 1.2, 2.5, 0.5, -0.9, 0.1, 0.3, 0.2]
    qd = np.linspace(-1.0, 1.0, 9)
    p = system.vector()
    M0, h0 = (np.asarray(x) for x in mass_and_bias(q, qd, p))
    w = np.array([0.8, -0.3, 0.02])
    M1, h1 = (np.asarray(x) for x in mass_and_bias(q, qd, p, w))
    np.testing.assert_allclose(h0.ravel()[6:9], [-0.6 * 0.7, 0.6 * 9.6, 0.0], atol=1e-15)
    np.testing.assert_allclose(h1.ravel()[6:9], [-0.6 * 0.7 - 0.8, 0.6 * 9.6 + 0.3, -0.02],
                               atol=1e-15)
    np.testing.assert_array_equal(M0, M1)
    np.testing.assert_array_equal(h0.ravel()[:6], h1.ravel()[:6])
    np.testing.assert_allclose(np.diag(M0)[6:9], [0.6, 0.6, 0.004], atol=1e-15)
