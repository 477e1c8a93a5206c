"""The controller's model, feedback, reference, sensors and metrics against references
written here (issue 8, item 7: mutation survivors).

* The task-space model with an external wrench against the plant; the Lie derivatives of
  Eq. (25) along a wrench that changes; e12 and its rate for a disc and an ellipse.
* The feedback of Section 3.2 places the poles of the characteristic polynomials
  (s - p)^3, (s - p)^4 with the integral, s - p_f: gains from ``np.poly``, checked by
  finite differences on the model; the closed loop of a short run follows the analytic
  error of the triple pole, and f_cc has the force pole's time constant.
* Eq. (45): the bound holds on Newton-consistent data and is exact without model errors.
* The reference: Hermite interpolation reproduces a cubic plan, rests past its end.
* Sensors: the tactile pose error is the estimate's, the force the noisy e12' F_1.
"""

from __future__ import annotations

import numpy as np
import pytest
from ctrl_helpers import BRANCHES, random_task_point

from controller.arms import Ball, System
from controller.control import DecouplingError, NonlinearController, Reference
from controller.metrics import eq45_check, time_constant
from controller.plant import Plant
from controller.reference import disc_e12, reference_table
from controller.sensing import contact_coordinates, estimate_pose
from controller.sensors import Sensors
from controller.simulate import simulate
from controller.task_space import TaskSpaceModel
from planner.shapes import Ellipse

ELLIPSE = Ellipse(0.13, 0.09)
ELLIPTIC = System(ball=Ball(radius=ELLIPSE.mean_radius, shape=ELLIPSE))
DISC = System()


def _zdd(qdd):
    return np.r_[qdd[6:9], qdd[0:3].sum(), qdd[3:6].sum()]


def _point(seed, system=DISC):
    zeta, zd, tau, c = random_task_point(np.random.default_rng(seed))
    return zeta, zd, tau, c, TaskSpaceModel(system, c, BRANCHES)


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


# ----------------------------------------------------------- the model with a wrench
@pytest.mark.parametrize("system", [DISC, ELLIPTIC], ids=["disc", "ellipse"])
def test_task_space_model_with_a_wrench_is_the_plant(system):
    """Eq. (7) f + g tau, Eqs. (8), (12) a + b tau and F_2, e12 = unit(P2 - P1): the plant's,
    with the same external wrench W on the object."""
    zeta, zd, tau, c, model = _point(21, system)
    w = np.array([0.8, -0.3, 0.02])
    model.wrench = w
    T = model.terms(zeta, zd)
    qdd, cs = Plant(system, c, wrench=w).contact(T.q, T.q_dot, tau)
    np.testing.assert_allclose(T.f + T.g @ tau, _zdd(qdd), atol=1e-8)
    np.testing.assert_allclose(T.a + T.b @ tau, cs.f1, atol=1e-8)
    np.testing.assert_allclose(T.a2 + T.b2 @ tau, cs.f2, atol=1e-8)
    np.testing.assert_allclose(T.e12, (cs.P2 - cs.P1) / np.linalg.norm(cs.P2 - cs.P1), atol=1e-13)
    _Phi, _L, z3, y2, F1, F2, e12 = model.control_terms(zeta, zd, tau)
    np.testing.assert_allclose(z3, _zdd(qdd), atol=1e-8)
    np.testing.assert_allclose(F1, cs.f1, atol=1e-8)
    np.testing.assert_allclose(F2, cs.f2, atol=1e-8)
    assert y2 == pytest.approx(e12 @ F1, abs=1e-12)
    np.testing.assert_allclose(e12, T.e12, atol=1e-14)
    # branches: the sign of theta_i2 is the elbow branch of each arm
    assert np.sign(T.q[1]) == BRANCHES[0] and np.sign(T.q[4]) == BRANCHES[1]


@pytest.mark.parametrize("system", [DISC, ELLIPTIC], ids=["disc", "ellipse"])
def test_lie_derivatives_follow_a_wrench_that_changes(system):
    """L_xi of Eq. (25) with W(t) = W + t W': the rate of (zeta'', y2) along the flow."""
    zeta, zd, tau, _c, model = _point(22, system)
    w, w_dot = np.array([0.5, -0.4, 0.03]), np.array([6.0, 4.0, -0.5])
    model.wrench, model.wrench_dot = w, w_dot
    _, L, z3, *_ = model.control_terms(zeta, zd, tau)

    def outs(s):
        model.wrench = w + s * w_dot
        _, _, z3_, y2_, *_ = model.control_terms(zeta + s * zd, zd + s * z3, tau)
        return np.r_[z3_, y2_]

    h = 1e-6
    fd = (outs(h) - outs(-h)) / (2 * h)
    np.testing.assert_allclose(L, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())


@pytest.mark.parametrize("system", [DISC, ELLIPTIC], ids=["disc", "ellipse"])
def test_contact_direction_and_its_rate(system):
    """e12 of contact_direction is the compiled contacts' unit(P2 - P1); its rate is the
    finite difference along zeta'; for a disc both are disc_e12's."""
    zeta, zd, _, _, model = _point(23, system)
    e, e_dot = model.contact_direction(zeta, zd)
    np.testing.assert_allclose(e, model.terms(zeta, zd).e12, atol=1e-13)
    h = 1e-6
    fd = (model.terms(zeta + h * zd, zd).e12 - model.terms(zeta - h * zd, zd).e12) / (2 * h)
    np.testing.assert_allclose(e_dot, fd, atol=1e-7)
    assert np.abs(e_dot).max() > 1e-2
    if system is DISC:
        d, d_dot = disc_e12(zeta[3], zeta[4], zd[3], zd[4])
        np.testing.assert_allclose(d, e, atol=1e-15)
        np.testing.assert_allclose(d_dot, e_dot, atol=1e-12)


# -------------------------------------------------------------------- the feedback
def _closed_loop_rates(model, zeta, zd, tau, u, z3):
    h = 1e-6
    p = model.control_terms(zeta + h * zd, zd + h * z3, tau + h * u)
    m = model.control_terms(zeta - h * zd, zd - h * z3, tau - h * u)
    return (p[2] - m[2]) / (2 * h), (p[3] - m[3]) / (2 * h)


@pytest.mark.parametrize("feedforward_phi", [True, False])
def test_feedback_places_the_poles_of_its_characteristic_polynomials(feedforward_phi):
    """y1''' + k2 y1'' + k1 y1' + k0 y1 = 0 with s^3 + k2 s^2 + k1 s + k0 = (s + 6)^3, and
    y2' = y2_d' + kf (y2_d - y2_measured) with kf = 4 (force pole -4); angles wrapped."""
    zeta, zd, tau, _c, model = _point(24)
    _, k2, k1, k0 = np.poly([-6.0] * 3)
    kf = np.poly([-4.0])[1]  # s + 4
    paper = {} if not feedforward_phi else {"feedforward_phi": True}  # off by default
    ctrl = NonlinearController(model, position_pole=-6.0, force_pole=-4.0, **paper)
    rng = np.random.default_rng(3)
    zeta_d = zeta + rng.normal(size=5) * 0.01 + np.r_[0, 0, 2 * np.pi, -2 * np.pi, 0]
    ref = Reference(zeta_d, rng.normal(size=5), rng.normal(size=5), rng.normal(size=5),
                    6.0, 2.5)
    _, _, _, y2_model, *_ = model.control_terms(zeta, zd, tau)
    out = ctrl(zeta, zd, tau, ref, y2_measured=y2_model + 0.3)
    assert out.y2 == y2_model + 0.3 and out.y2_model == pytest.approx(y2_model, abs=1e-14)
    zddd, y2_dot = _closed_loop_rates(model, zeta, zd, tau, out.u, out.z3)
    ff = np.ones(5) if feedforward_phi else np.r_[1.0, 1.0, 1.0, 0.0, 0.0]
    e0 = ref.zeta_d - zeta
    e0[2:] = _wrap(e0[2:])
    v1 = (ff * ref.zeta_d_dddot + k2 * (ff * ref.zeta_d_ddot - out.z3)
          + k1 * (ff * ref.zeta_d_dot - zd) + k0 * e0)
    np.testing.assert_allclose(zddd, v1, rtol=1e-5, atol=1e-4)
    assert y2_dot == pytest.approx(2.5 + kf * (6.0 - (y2_model + 0.3)), abs=1e-4)
    # Eq. (25): the decoupling matrix from the model's terms, and its condition number
    T = model.terms(zeta, zd)
    assert out.condition == pytest.approx(np.linalg.cond(np.vstack([T.g, T.e12 @ T.b])),
                                          rel=1e-6)
    with pytest.raises(DecouplingError, match=r"at t = 0\.250 s") as err:
        NonlinearController(model, max_condition=out.condition * (1 - 1e-6))(zeta, zd, tau, ref,
                                                                             t=0.25)
    assert err.value.t == 0.25 and err.value.condition == pytest.approx(out.condition)
    NonlinearController(model, max_condition=out.condition * (1 + 1e-6))(zeta, zd, tau, ref)


def test_integral_action_places_four_poles():
    """position_integral: (s + 6)^4 = s^4 + k2 s^3 + k1 s^2 + k0 s + ki on the integral of
    the error; the integral grows by dt e per call."""
    zeta, zd, tau, _c, model = _point(25)
    _, k2, k1, k0, ki = np.poly([-6.0] * 4)
    ctrl = NonlinearController(model, position_pole=-6.0, position_integral=True)
    ref = Reference(zeta + np.r_[0.004, -0.003, 0.02, 0.01, -0.01], np.zeros(5), np.zeros(5),
                    np.zeros(5), 6.0)
    e0 = ref.zeta_d - zeta
    dt = 0.01
    for integral in (np.zeros(5), dt * e0):
        out = ctrl(zeta, zd, tau, ref, dt=dt)
        zddd, _ = _closed_loop_rates(model, zeta, zd, tau, out.u, out.z3)
        v1 = -k2 * out.z3 - k1 * zd + k0 * e0 + ki * integral  # the reference at rest
        np.testing.assert_allclose(zddd, v1, rtol=1e-5, atol=1e-4)


def test_holding_torque_gives_the_asked_acceleration_and_squeeze_on_the_plant():
    """f + g tau = zeta'' and e12' (a + b tau) = y2 (Eqs. (7), (8)): on the plant itself."""
    zeta, zd, _, c, model = _point(26, ELLIPTIC)
    ctrl = NonlinearController(model)
    zdd = np.array([0.3, -0.2, 0.5, 0.1, -0.4])
    tau = ctrl.holding_torque(zeta, 7.5, zd, zdd)
    T = model.terms(zeta, zd)
    qdd, cs = Plant(ELLIPTIC, c).contact(T.q, T.q_dot, tau)
    np.testing.assert_allclose(_zdd(qdd), zdd, atol=1e-8)
    assert T.e12 @ cs.f1 == pytest.approx(7.5, abs=1e-8)
    rest = ctrl.holding_torque(zeta, 7.5)
    qdd0, _ = Plant(ELLIPTIC, c).contact(model.q(zeta), np.zeros(9), rest)
    np.testing.assert_allclose(_zdd(qdd0), 0.0, atol=1e-8)


# ------------------------------------------------------ a short closed-loop run
@pytest.fixture(scope="module")
def offset_run():
    """0.6 s of the paper's task from a 2 mm / 1 mm / 0.01 rad offset, poles -8 and -5."""
    return simulate("paper", duration=0.6, initial_offset=(0.002, -0.001, 0.01),
                    position_pole=-8.0, force_pole=-5.0)


def test_closed_loop_error_is_the_triple_poles_response(offset_run):
    """e = zeta_d - zeta solves e''' + k2 e'' + k1 e' + k0 e = 0 with a triple root p = -8:
    e = (e0 + (e0' - p e0) t + (e0'' - 2 p e0' + p^2 e0) t^2 / 2) exp(p t), started at rest
    (e0' = 0, e0'' = zeta_d''(0)); within 3 % of the offset (a 1 kHz digital loop)."""
    tr = offset_run.traj
    t = tr["t"] - tr["t"][0]
    e = tr["zeta_d"] - tr["zeta"]
    roots = np.roots(np.poly([-8.0] * 3))
    assert np.allclose(roots, -8.0, atol=1e-4)
    p = -8.0
    for k, e0 in ((0, -0.002), (1, 0.001), (2, -0.01)):
        e2 = tr["zeta_d_ddot"][0, k]
        analytic = (e0 - p * e0 * t + 0.5 * (e2 + p * p * e0) * t**2) * np.exp(p * t)
        assert e[0, k] == pytest.approx(e0, abs=1e-12)
        assert np.abs(e[:, k] - analytic).max() < 0.03 * abs(e0), k


def test_closed_loop_force_has_the_force_poles_time_constant(offset_run):
    """f_cc covers 63.2 % of its step to f_cc^d in 1/5 s (pole -5), measured here."""
    tr = offset_run.traj
    t, f = tr["t"] - tr["t"][0], tr["f_cc"]
    target = tr["f_cc_d"][0]
    reached = t[np.flatnonzero((f - f[0]) / (target - f[0]) >= 1 - np.exp(-1))[0]]
    assert reached == pytest.approx(0.2, abs=0.01)
    assert offset_run.metrics["f_cc_time_constant_s"] == reached
    b, g = offset_run.plant.system.ball, np.asarray(offset_run.plant.system.gravity)
    np.testing.assert_allclose(b.mass * tr["qdd"][:-1, 6:8],
                               tr["f1"][:-1] + tr["f2"][:-1] + b.mass * g
                               + tr["wrench"][:-1, :2], atol=1e-9)


# ------------------------------------------------------------------------ Eq. (45)
def _eq45_data(rng, n, m, md, same_accel=False):
    g = np.array([0.0, -9.81])
    ang = rng.uniform(-0.5, 0.5, n)
    e = np.column_stack([np.cos(ang), np.sin(ang)])
    rdd = rng.normal(size=(n, 2))
    rdd_d = rdd if same_accel else rdd + rng.normal(size=(n, 2)) * 0.3
    w = rng.normal(size=(n, 2)) * 0.2
    f1 = rng.normal(size=(n, 2)) * 4 + 6 * e
    f2 = m * (rdd - g) - w - f1  # Newton for the true mass, Eq. (6)
    f_cc = np.minimum(np.einsum("ij,ij->i", f1, e), -np.einsum("ij,ij->i", f2, e))  # Eq. (19)
    traj = {"e12": e, "qdd": np.column_stack([np.zeros((n, 6)), rdd, np.zeros(n)]),
            "zeta_d_ddot": np.column_stack([rdd_d, np.zeros((n, 3))]), "f1": f1,
            "f_cc_d": rng.uniform(3, 12, n), "f_cc": f_cc, "wrench": np.column_stack(
                [w, np.zeros(n)])}
    return traj, g


def test_eq45_bound_holds_on_newton_consistent_data_and_is_exact_without_errors():
    """|e_cc| <= |e_1| + m |e_r| + |e_w| + |dm| |r_d''| for any forces obeying Newton; with
    the true mass and acceleration e_cc = e_1 (Eqs. (38)-(42)); each term enters as written."""
    rng = np.random.default_rng(45)
    m = 0.43
    sys_true = System()
    for md, same in ((0.43, True), (0.6, False), (0.3, False)):
        traj, g = _eq45_data(rng, 400, m, md, same)
        est = System(ball=Ball(mass=md))
        out = eq45_check(traj, sys_true, est)
        np.testing.assert_allclose(out["e_cc"], traj["f_cc_d"] - traj["f_cc"], atol=1e-12)
        assert np.all(np.abs(out["e_cc"]) <= out["bound"] + 1e-12)
        e = traj["e12"]
        s = np.einsum("ij,ij->i", md * (traj["zeta_d_ddot"][:, :2] - g) - traj["wrench"][:, :2], e)
        f1d = traj["f_cc_d"] + 0.5 * (np.abs(s) + s)  # Eq. (38)
        np.testing.assert_allclose(out["e_1"], f1d - np.einsum("ij,ij->i", traj["f1"], e),
                                   atol=1e-12)
        extra = (m * np.linalg.norm(traj["zeta_d_ddot"][:, :2] - traj["qdd"][:, 6:8], axis=1)
                 + abs(md - m) * (np.abs(e @ g) + np.linalg.norm(traj["zeta_d_ddot"][:, :2],
                                                                  axis=1)))
        np.testing.assert_allclose(out["bound"], np.abs(out["e_1"]) + extra, atol=1e-12)
        if same:
            np.testing.assert_allclose(out["e_cc"], out["e_1"], atol=1e-12)
        else:  # the bound is not loose everywhere: within 1 % somewhere
            assert np.min(out["bound"] - np.abs(out["e_cc"])) < 0.01 * np.median(out["bound"])


def test_time_constant_of_an_exponential_from_either_side():
    t = 0.3 + np.arange(2001) * 1e-3
    for y0, target, tau in ((3.0, 10.0, 0.1), (15.0, 10.0, 0.25)):
        y = target + (y0 - target) * np.exp(-(t - t[0]) / tau)
        assert time_constant(t, y, target) == pytest.approx(tau, abs=1.01e-3)
    assert np.isnan(time_constant(t, np.full_like(t, 4.0), 4.0))
    assert np.isnan(time_constant(t, 3.0 + 0.5 * (t - t[0]), 10.0))  # never 63 % of the way


# --------------------------------------------------------------------- reference
def test_reference_reproduces_a_cubic_plan_and_rests_past_its_end():
    """Every order of a cubic pose, phi, f_cc^d, wrench and torque plan is exact between
    the 0.1 s samples; past the end the last sample holds, its rates zero."""
    t = np.linspace(0.0, 1.0, 11)
    cp = np.array([[0.1, 0.2, -0.3, 0.4], [0.3, -0.1, 0.2, 0.1], [0.0, 0.5, -0.2, -0.6],
                   [0.4, 0.1, 0.3, -0.2], [2.7, -0.2, 0.1, 0.5]])  # (5, 4) cubic coefficients

    def poly(k, at):  # k-th derivative of each row's cubic, (len(at), 5)
        return np.column_stack([np.polyval(np.polyder(row[::-1], k) if k else row[::-1], at)
                                for row in cp])

    W = np.column_stack([0.2 + 0.1 * t - 0.3 * t**2, 0.5 * t**3, -0.1 + 0 * t])
    plan = {"t": t, "pose": poly(0, t)[:, :3], "pose_dot": poly(1, t)[:, :3],
            "pose_ddot": poly(2, t)[:, :3], "pose_dddot": poly(3, t)[:, :3],
            "phi1": poly(0, t)[:, 3], "phi2": poly(0, t)[:, 4], "phi1_dot": poly(1, t)[:, 3],
            "phi2_dot": poly(1, t)[:, 4], "phi1_ddot": poly(2, t)[:, 3],
            "phi2_ddot": poly(2, t)[:, 4], "f_cc_desired": 8.0 + 2.0 * t,
            "external_wrench": W, "tau1": np.column_stack([t**3, 1 - t, 2 + 0 * t]),
            "tau2": np.column_stack([-t, t**2, 0.5 + 0 * t])}
    at = np.array([0.0, 0.037, 0.5, 0.96, 1.0])
    tab = reference_table(plan, np.r_[at, 1.3])
    for k, z in enumerate((tab.zeta, tab.zeta_dot, tab.zeta_ddot, tab.zeta_dddot)):
        np.testing.assert_allclose(z[:-1], poly(k, at), atol=1e-10, err_msg=str(k))
        if k:
            np.testing.assert_allclose(z[-1], 0.0, atol=0)
    np.testing.assert_allclose(tab.zeta[-1], poly(0, [1.0])[0], atol=1e-12)
    np.testing.assert_allclose(tab.f_cc_d, 8.0 + 2.0 * np.r_[at, 1.0], atol=1e-12)
    np.testing.assert_allclose(tab.f_cc_d_dot, np.r_[np.full(5, 2.0), 0.0], atol=1e-10)
    np.testing.assert_allclose(tab.wrench[:-1], np.column_stack(
        [0.2 + 0.1 * at - 0.3 * at**2, 0.5 * at**3, -0.1 + 0 * at]), atol=1e-12)
    np.testing.assert_allclose(tab.wrench_dot[:-1], np.column_stack(
        [0.1 - 0.6 * at, 1.5 * at**2, 0 * at]), atol=1e-10)
    np.testing.assert_allclose(tab.wrench_dot[-1], 0.0, atol=0)
    np.testing.assert_allclose(tab.tau1[:-1], np.column_stack([at**3, 1 - at, 2 + 0 * at]),
                               atol=1e-12)
    np.testing.assert_allclose(tab.tau2[-1], [-1.0, 1.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(tab.t, np.r_[at, 1.3], atol=0)


def test_disc_e12_is_the_unit_chord_and_its_rate():
    """Contacts P_i = r_O - R n_i: e12 = unit(n_1 - n_2), its rate by differences."""
    p1, p2, w1, w2 = 0.4, 2.6, 0.7, -1.1
    n = lambda a: np.array([np.cos(a), np.sin(a)])
    e, e_dot = disc_e12(p1, p2, w1, w2)
    np.testing.assert_allclose(e, (n(p1) - n(p2)) / np.linalg.norm(n(p1) - n(p2)), atol=1e-15)
    h = 1e-6
    fd = (disc_e12(p1 + h * w1, p2 + h * w2)[0] - disc_e12(p1 - h * w1, p2 - h * w2)[0]) / (2 * h)
    np.testing.assert_allclose(e_dot, fd, atol=1e-8)


# ------------------------------------------------------------------------ sensors
def test_tactile_pose_error_is_the_estimate_from_shifted_contacts():
    """Sensors.pose shifts the pose as estimate_pose does for contacts read dd off (r_O by
    the mean of dd_i t_i, phi_O by the mean dd_i / R); Sensors.force is e12' (F_1 + noise)."""
    zeta, _zd, _, c, model = _point(27)
    q = model.q(zeta)
    arms = (DISC.arm1, DISC.arm2)
    d = contact_coordinates(q, arms)
    sens = Sensors(np.random.default_rng(5), 0.11, tactile_noise=1e-3, force_noise=0.2,
                   force_from_sensor=True)
    replica = np.random.default_rng(5)
    dd = replica.normal(0.0, 1e-3, 2)
    measured = sens.pose(zeta)
    base = estimate_pose(q[:6], d, arms, 0.11, c).zeta
    shifted = estimate_pose(q[:6], d + dd, arms, 0.11, c).zeta
    np.testing.assert_allclose(base, zeta, atol=1e-12)
    np.testing.assert_allclose(measured - zeta, shifted - base, atol=1e-14)
    F1 = np.array([4.0, -1.0])
    noise = replica.normal(0.0, 0.2, 2)
    e12 = disc_e12(measured[3], measured[4])[0]
    assert sens.force(F1, measured) == pytest.approx(e12 @ (F1 + noise), abs=1e-14)
    quiet = Sensors(np.random.default_rng(5), 0.11)
    np.testing.assert_array_equal(quiet.pose(zeta), zeta)
    assert quiet.force(F1, zeta) is None
    enc = Sensors(np.random.default_rng(0), 0.11, backlash=0.02)
    tau = np.array([1.0, -2.0, 0.0, 3.0, -0.1, 0.5])
    np.testing.assert_allclose(enc.encoders(q[:6], tau), q[:6] + 0.01 * np.sign(tau), atol=1e-15)


def test_reference_of_a_three_sample_plan_is_exact_for_a_quadratic():
    """Three samples: the splines drop to degree 2 and still reproduce a quadratic plan; a
    constant f_cc^d and wrench have rates exactly zero."""
    t = np.array([0.0, 0.5, 1.0])
    x, xd, xdd = 0.1 + 0.2 * t - 0.3 * t**2, 0.2 - 0.6 * t, np.full(3, -0.6)
    plan = {"t": t, "pose": np.column_stack([x, 2 * x, -x]),
            "pose_dot": np.column_stack([xd, 2 * xd, -xd]),
            "pose_ddot": np.column_stack([xdd, 2 * xdd, -xdd]), "pose_dddot": np.zeros((3, 3)),
            "phi1": x, "phi2": 3 - x, "phi1_dot": xd, "phi2_dot": -xd, "phi1_ddot": xdd,
            "phi2_ddot": -xdd, "f_cc_desired": np.full(3, 9.0),
            "external_wrench": np.tile([0.1, -0.2, 0.01], (3, 1)),
            "tau1": np.column_stack([t**2, t, 0 * t]), "tau2": np.zeros((3, 3))}
    at = np.array([0.1, 0.45, 0.8])
    tab = reference_table(plan, at)
    xa = 0.1 + 0.2 * at - 0.3 * at**2
    np.testing.assert_allclose(tab.zeta, np.column_stack([xa, 2 * xa, -xa, xa, 3 - xa]),
                               atol=1e-12)
    np.testing.assert_allclose(tab.zeta_ddot[:, 0], -0.6, atol=1e-12)
    np.testing.assert_allclose(tab.tau1[:, 0], at**2, atol=1e-12)
    np.testing.assert_array_equal(tab.f_cc_d_dot, 0.0)
    np.testing.assert_array_equal(tab.wrench_dot, 0.0)
    np.testing.assert_array_equal(tab.f_cc_d, 9.0)


# ------------------------------------------------- round 3 (every 4th mutant's survivors)
def test_numpy_and_casadi_angle_wraps_agree_on_the_branch_points():
    """The compiled loop's wrap (C's fmod, truncating) is numpy's floor ``%`` to [-pi, pi):
    also at the branch points e = +-pi (wrapped to -pi) and at odd multiples of pi."""
    import casadi as ca

    from controller.control import CASADI, NUMPY

    for angles in ([np.pi, -np.pi], [0.0, 2 * np.pi], [-2.5, 4.0], [7.0, -7.0]):
        e = np.r_[0.1, -0.2, 0.3, angles]
        want = np.r_[e[:2], (e[2:] + np.pi) % (2 * np.pi) - np.pi]
        np.testing.assert_array_equal(NUMPY.wrap(e), want)
        np.testing.assert_allclose(np.asarray(ca.evalf(CASADI.wrap(ca.DM(e)))).ravel(), want,
                                   rtol=0, atol=1e-15)
    assert NUMPY.wrap(np.r_[0, 0, 0, np.pi, -np.pi])[3:].tolist() == [-np.pi, -np.pi]


def test_control_output_carries_the_plants_contact_forces_at_the_torque_state():
    """F_1, F_2, e12, z3 and y2 of the controller's output are those of the plant (its KKT
    solve, Eqs. (5)-(6)) at q(zeta) with the torque state tau."""
    zeta, zd, tau, c, model = _point(31)
    ref = Reference(zeta, np.zeros(5), np.zeros(5), np.zeros(5), 6.0)
    out = NonlinearController(model)(zeta, zd, tau, ref, y2_measured=5.5)
    T = model.terms(zeta, zd)
    qdd, cs = Plant(DISC, c).contact(T.q, T.q_dot, tau)
    np.testing.assert_allclose(out.F1, cs.f1, atol=1e-8)
    np.testing.assert_allclose(out.F2, cs.f2, atol=1e-8)
    np.testing.assert_allclose(out.e12, (cs.P2 - cs.P1) / np.linalg.norm(cs.P2 - cs.P1),
                               atol=1e-13)
    np.testing.assert_allclose(out.z3, _zdd(qdd), atol=1e-8)
    assert out.y2_model == pytest.approx(out.e12 @ cs.f1, abs=1e-8) and out.y2 == 5.5


def test_the_papers_position_loop_has_no_memory_of_the_error():
    """Without position_integral, Eq. (27) is static in the error: the same state gives the
    same u call after call (dt > 0), the integral stays zero and ki is 0."""
    zeta, zd, tau, _c, model = _point(32)
    ctrl = NonlinearController(model)
    ref = Reference(zeta + np.r_[0.004, -0.003, 0.02, 0.01, -0.01], np.zeros(5), np.zeros(5),
                    np.zeros(5), 6.0)
    u = [ctrl(zeta, zd, tau, ref, dt=0.05).u for _ in range(3)]
    np.testing.assert_array_equal(u[1], u[0])
    np.testing.assert_array_equal(u[2], u[0])
    np.testing.assert_array_equal(ctrl.integral, np.zeros(5))
    assert ctrl.gains()[3] == 0.0


@pytest.mark.parametrize("backlash", [0.02, 1.0, 2.5])
def test_encoders_read_half_the_backlash_on_the_side_of_the_torque(backlash):
    """theta_m = theta + b/2 sign(tau) [rad] for any backlash b; exact with b = 0."""
    theta = np.array([0.3, -0.2, 1.1, 2.0, 0.4, -0.7])
    tau = np.array([1.0, -2.0, 0.0, 3.0, -0.1, 0.5])
    enc = Sensors(np.random.default_rng(0), 0.11, backlash=backlash)
    np.testing.assert_allclose(enc.encoders(theta, tau), theta + 0.5 * backlash * np.sign(tau),
                               rtol=0, atol=1e-15)
    np.testing.assert_array_equal(Sensors(np.random.default_rng(0), 0.11).encoders(theta, tau),
                                  theta)


def test_reference_of_a_plan_without_wrench_or_torques_has_them_zero():
    """A plan without ``external_wrench``, ``tau1``, ``tau2``: W = 0 (its rate 0) and the
    planned torques are zero, (K, 3) each."""
    t = np.array([0.0, 0.5, 1.0])
    x = 0.1 + 0.2 * t
    plan = {"t": t, "pose": np.column_stack([x, x, x]),
            "pose_dot": np.full((3, 3), 0.2), "pose_ddot": np.zeros((3, 3)),
            "pose_dddot": np.zeros((3, 3)), "phi1": x, "phi2": 3 - x,
            "phi1_dot": np.full(3, 0.2), "phi2_dot": np.full(3, -0.2), "phi1_ddot": 0 * t,
            "phi2_ddot": 0 * t, "f_cc_desired": np.full(3, 9.0)}
    tab = reference_table(plan, np.array([0.2, 0.7]))
    for col in (tab.wrench, tab.wrench_dot, tab.tau1, tab.tau2):
        assert col.shape == (2, 3) and not col.any()
    np.testing.assert_allclose(tab.zeta[:, 0], 0.1 + 0.2 * np.array([0.2, 0.7]), atol=1e-12)


def test_estimate_pose_refuses_a_radius_that_is_not_positive():
    """R = 0 [m] would divide by zero in phi_O = phi_i + (d_i - c_i) / R: refused by name."""
    from controller.sensing import SensingError

    arms = (DISC.arm1, DISC.arm2)
    theta = np.array([0.3, -0.2, 1.1, 2.0, 0.4, -0.7])
    for radius in (0.0, -0.1):
        with pytest.raises(SensingError, match="radius"):
            estimate_pose(theta, np.zeros(2), arms, radius, np.zeros(2))
