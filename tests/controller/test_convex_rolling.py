"""Any convex object rolling on flat palms: plant, task-space model and controller.

An ellipse (semi-axes 0.13 m, 0.09 m) goes through the same code as the disc, from
the planner's :class:`planner.shapes.SupportShape`: the contact constraints of
:mod:`controller.contact` (palm plane through P_i = r_O - h n_i - h' t_i, and the
rolling integral), the task-space model of Eqs. (7)-(14), the Section 3.2
controller. Shown here: the rolling terms against quadrature, rolling without slip
(material velocities and d_i' = -(h + h'') psi_i'), Eqs. (7)/(12) against the plant,
energy and constraints of the free closed chain, the planner's contact points, the
closed loop on Eq. (35) and on a figure-eight, and an ellipse of equal semi-axes
against the disc.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from ctrl_helpers import BRANCHES, random_task_point
from scipy.integrate import quad

import planner
from controller.arms import Ball, System, _arm_dict, palm_frame
from controller.contact import rolling_constants
from controller.plant import Plant
from controller.simulate import PAPER_REQUEST, simulate
from controller.task_space import TaskSpaceModel
from planner.shapes import Circle, Ellipse

ELLIPSE = Ellipse(0.13, 0.09)
SHAPE = {"kind": "ellipse", "semi_axes": [0.13, 0.09]}


def _system(shape=ELLIPSE, **kw) -> System:
    return System(ball=Ball(radius=shape.mean_radius, shape=shape), **kw)


def _request(**over):
    req = copy.deepcopy(PAPER_REQUEST)
    req["object"]["shape"] = dict(SHAPE)
    req.update(over)
    return req


def test_rolling_terms_are_h_h_prime_and_the_integral_of_h():
    for chi in (-2.7, -0.4, 0.0, 0.3, 1.9):
        h, dh, rolled = ELLIPSE.rolling_terms(chi)
        psi = chi + np.pi
        assert h == pytest.approx(float(ELLIPSE.h(psi)), abs=1e-15)
        assert dh == pytest.approx(float(ELLIPSE.h(psi, 1)), abs=1e-15)
        ref = quad(lambda u: float(ELLIPSE.h(u)), np.pi, psi, epsabs=1e-14, epsrel=1e-13, limit=200)[0]
        assert rolled == pytest.approx(ref, abs=1e-14)
    assert Circle(0.11).rolling_terms(0.5) == (0.11, 0.0, 0.11 * 0.5)
    with pytest.raises(ValueError, match="too elongated"):
        Ellipse(0.5, 0.01).rolling_terms(0.0)


@pytest.mark.parametrize("seed", range(4))
def test_eq7_eq12_task_space_matches_plant_for_an_ellipse(seed):
    """f + g tau, a + b tau of the model equal the plant's accelerations and forces."""
    system = _system()
    rng = np.random.default_rng(seed)
    zeta, zd, tau, c = random_task_point(rng)
    T = TaskSpaceModel(system, c, BRANCHES).terms(zeta, zd)
    plant = Plant(system, c)
    assert np.max(np.abs(plant.residual(T.q))) < 1e-14
    assert np.max(np.abs(plant.constraint_jacobian(T.q) @ T.q_dot)) < 1e-13
    qdd, cs = plant.contact(T.q, T.q_dot, tau)
    zdd_plant = np.r_[qdd[6:9], qdd[0:3].sum(), qdd[3:6].sum()]
    zdd_model = T.f + T.g @ tau  # Eq. (7)
    assert np.max(np.abs(zdd_model - zdd_plant)) / max(np.max(np.abs(zdd_plant)), 1) < 1e-8
    for F_model, F_plant in ((T.a + T.b @ tau, cs.f1), (T.a2 + T.b2 @ tau, cs.f2)):
        assert np.max(np.abs(F_model - F_plant)) / max(np.max(np.abs(F_plant)), 1) < 1e-8
    # the contact point is on the ellipse, where its outward normal is -n_i
    R = np.array([[np.cos(T.q[8]), -np.sin(T.q[8])], [np.sin(T.q[8]), np.cos(T.q[8])]])
    for P, n in ((cs.P1, cs.n1), (cs.P2, cs.n2)):
        body = R.T @ (P - T.q[6:8])
        assert (body[0] / 0.13) ** 2 + (body[1] / 0.09) ** 2 == pytest.approx(1, abs=1e-13)
        grad = R @ np.array([body[0] / 0.13**2, body[1] / 0.09**2])
        np.testing.assert_allclose(grad / np.linalg.norm(grad), -n, atol=1e-13)


@pytest.mark.parametrize("seed", range(3))
def test_rolling_without_slip_on_the_ellipse(seed):
    """On A q_dot = 0 the body's and the palm's material points at P_i move together,
    and the contact moves along the palm at the arc-length rate d_i' = -(h + h'') psi_i'."""
    system = _system()
    rng = np.random.default_rng(10 + seed)
    zeta, zd, _, c = random_task_point(rng)
    T = TaskSpaceModel(system, c, BRANCHES).terms(zeta, zd)
    plant = Plant(system, c)
    _, cs = plant.contact(T.q, T.q_dot, np.zeros(6))
    eps = 1e-6
    _, cs_next = plant.contact(T.q + eps * T.q_dot, T.q_dot, np.zeros(6))
    _, cs_prev = plant.contact(T.q - eps * T.q_dot, T.q_dot, np.zeros(6))
    for i, (arm, P, d) in enumerate(((system.arm1, cs.P1, cs.d[0]), (system.arm2, cs.P2, cs.d[1]))):
        th, thd = T.q[3 * i:3 * i + 3], T.q_dot[3 * i:3 * i + 3]

        def palm_point(theta, arm=arm, d=d):
            E, _n, t, _ = palm_frame([float(x) for x in theta], _arm_dict(arm))
            return np.array([float(E[0] + d * t[0]), float(E[1] + d * t[1])])

        v_palm = (palm_point(th + eps * thd) - palm_point(th - eps * thd)) / (2 * eps)
        rel = P - T.q[6:8]
        v_obj = T.q_dot[6:8] + T.q_dot[8] * np.array([-rel[1], rel[0]])
        np.testing.assert_allclose(v_obj, v_palm, atol=1e-8)
        d_dot = (cs_next.d[i] - cs_prev.d[i]) / (2 * eps)
        psi = zeta[3 + i] - zeta[2] + np.pi
        psi_dot = zd[3 + i] - zd[2]
        rho = float(ELLIPSE.h(psi) + ELLIPSE.h(psi, 2))  # radius of curvature
        assert d_dot == pytest.approx(-rho * psi_dot, abs=1e-8)


def test_free_closed_chain_conserves_energy_and_constraints():
    """Gravity off, torques zero: energy constant to 1e-9 relative, |C(q)| < 1e-9 m (1 s)."""
    system = _system(gravity=(0.0, 0.0))
    rng = np.random.default_rng(3)
    zeta, zd, _, c = random_task_point(rng)
    T = TaskSpaceModel(system, c, BRANCHES).terms(zeta, zd * 0.5)
    plant = Plant(system, c)
    q, qd = T.q, T.q_dot
    E0 = plant.energy(q, qd)
    d0 = plant.contact(q, qd, np.zeros(6))[1].d
    worst = 0.0
    for k in range(1000):
        q, qd, _, _ = plant.advance(k * 1e-3, q, qd, np.zeros(6), 1e-3)
        worst = max(worst, abs(plant.energy(q, qd) - E0))
    assert E0 > 0.1
    assert worst / E0 < 1e-9
    assert plant.max_drift < 1e-9 and plant.max_step_defect < 1e-9
    # it really rolled: the body turned and both contacts moved along their palms
    assert abs(q[8] - zeta[2]) > 0.1
    assert np.all(np.abs(plant.contact(q, qd, np.zeros(6))[1].d - d0) > 1e-3)


def test_a_round_ellipse_is_the_disc():
    """Ellipse(R, R) (h closed form, rolling integral by its series) gives the disc's dynamics."""
    disc, round_ellipse = System(), _system(Ellipse(0.11, 0.11))
    rng = np.random.default_rng(7)
    zeta, zd, tau, c = random_task_point(rng)
    Ta = TaskSpaceModel(disc, c, BRANCHES).terms(zeta, zd)
    Tb = TaskSpaceModel(round_ellipse, c, BRANCHES).terms(zeta, zd)
    np.testing.assert_allclose(Tb.q, Ta.q, atol=1e-12)
    np.testing.assert_allclose(Tb.f + Tb.g @ tau, Ta.f + Ta.g @ tau, atol=1e-9)
    qa, ca_ = Plant(disc, c).contact(Ta.q, Ta.q_dot, tau)
    qb, cb = Plant(round_ellipse, c).contact(Ta.q, Ta.q_dot, tau)
    np.testing.assert_allclose(qb, qa, atol=1e-9)
    np.testing.assert_allclose(cb.f1, ca_.f1, atol=1e-9)
    np.testing.assert_allclose(rolling_constants(round_ellipse.ball.support, zeta),
                               rolling_constants(disc.ball.support, zeta), atol=1e-15)


def test_simulated_contacts_are_the_planners():
    """At t = 0 the plant's contact points are the plan's contact1/contact2 (same h, same psi)."""
    req = _request()
    req["trajectory"]["duration"] = 0.2
    plan = planner.plan(req)
    r = simulate({"request": req, "duration": 0.01, "start": "on_plan"})
    q0 = r.traj["q"][0]
    system = r.plant.system
    cs = r.plant.contact(q0, r.traj["qd"][0], np.zeros(6))[1]
    np.testing.assert_allclose(cs.P1, np.asarray(plan.contact1)[0], atol=1e-12)
    np.testing.assert_allclose(cs.P2, np.asarray(plan.contact2)[0], atol=1e-12)
    assert system.ball.shape == ELLIPSE
    np.testing.assert_allclose(r.traj["d"][0], 0.0, atol=1e-15)


RATE, T_PLAN = 100.0, 1.4
W = 2 * np.pi / 2.0  # [rad/s] one figure-eight in 2 s


def _figure_eight():
    t = np.arange(round(T_PLAN * RATE) + 1) / RATE
    return {"kind": "samples", "t": t.tolist(), "x": (0.2 + 0.04 * np.sin(W * t)).tolist(),
            "y": (0.3 + 0.02 * np.sin(2 * W * t)).tolist(), "phi": [0.0] * len(t)}


TASKS = {
    "eq35": ({"trajectory": {**PAPER_REQUEST["trajectory"], "duration": T_PLAN}}, "rest"),
    "figure_eight": ({"trajectory": _figure_eight()}, "on_plan"),
}


@pytest.fixture(scope="module", params=list(TASKS))
def ellipse_run(request):
    over, start = TASKS[request.param]
    return request.param, simulate({"request": _request(**over), "duration": 1.2,
                                    "start": start})


def test_ellipse_tracks_to_0_1_mm_after_1s_without_slip(ellipse_run):
    name, r = ellipse_run
    m = r.metrics
    assert r.plant.system.ball.shape == ELLIPSE, name
    assert m["max_abs_error_after_1s_x_m"] < 1e-4, name
    assert m["max_abs_error_after_1s_y_m"] < 1e-4, name
    assert m["slip_events"] == 0 and m["separation_events"] == 0, name
    assert m["palm_edge_events"] == 0, name
    assert m["max_friction_angle_rad"] < np.arctan(0.5), name
    assert m["max_constraint_drift_m"] < 1e-9, name


def test_ellipse_run_obeys_newton_with_forces_at_the_contacts(ellipse_run):
    """m a = f1 + f2 + m g on the logged columns; I phi'' = sum (P_i - r_O) x f_i, Eq. (6)."""
    name, r = ellipse_run
    tr, system = r.traj, r.plant.system
    b, g = system.ball, np.asarray(system.gravity)
    np.testing.assert_allclose(b.mass * tr["qdd"][:-1, 6:8],
                               tr["f1"][:-1] + tr["f2"][:-1] + b.mass * g, atol=1e-7)
    for k in range(0, len(tr["t"]), 100):
        qdd, cs = r.plant.contact(tr["q"][k], tr["qd"][k], tr["tau_applied"][k], tr["t"][k])
        moment = 0.0
        for P, f in ((cs.P1, cs.f1), (cs.P2, cs.f2)):
            rel = P - tr["q"][k, 6:8]
            moment += rel[0] * f[1] - rel[1] * f[0]
        assert b.I * qdd[8] == pytest.approx(moment, abs=1e-9), name
        np.testing.assert_allclose(b.mass * qdd[6:8], cs.f1 + cs.f2 + b.mass * g, atol=1e-9)
