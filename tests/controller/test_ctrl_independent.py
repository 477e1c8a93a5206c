"""Checks against computations independent of the package's own model code.

* D_i and b_i of Eq. (5) against a Lagrangian written here from Table 1 alone
  (link COMs from the proximal joint, inertia about the COM, Christoffel
  symbols by central differences of D).
* The plant's accelerations and contact forces against Newton-Euler for the
  ball (Eq. (6)) and Eq. (5) for each arm, with the contact at P = r_O - R n.
* Acceptance figures of the paper scenario (Section 5.1) that need two runs:
  feed-forward of the planned phi rates removes Figure 8's lag (>= 10x).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from ctrl_helpers import BRANCHES, random_task_point

from controller.arms import System, _arm_dict, inertia_and_bias, robot1, robot2
from controller.plan_source import InProcessPlanSource
from controller.plant import Plant
from controller.simulate import preset, run
from controller.task_space import TaskSpaceModel

G = np.array([0.0, -9.81])


def _fk(th, arm):
    a = np.cumsum(th)
    u = [np.array([np.cos(x), np.sin(x)]) for x in a]
    joints = [np.asarray(arm.base, float)]
    for j in range(3):
        joints.append(joints[-1] + arm.lengths[j] * u[j])
    coms = [joints[j] + arm.com[j] * u[j] for j in range(3)]
    return joints, coms


def _D(th, arm):
    joints, coms = _fk(th, arm)
    D = np.zeros((3, 3))
    for j in range(3):
        Jv, Jw = np.zeros((2, 3)), np.zeros(3)
        for k in range(j + 1):
            r = coms[j] - joints[k]
            Jv[:, k] = [-r[1], r[0]]
            Jw[k] = 1.0
        D += arm.masses[j] * Jv.T @ Jv + arm.inertia[j] * np.outer(Jw, Jw)
    return D


def _b(th, thd, arm, h=1e-6):
    dD = [(_D(th + h * e, arm) - _D(th - h * e, arm)) / (2 * h) for e in np.eye(3)]
    c = np.zeros(3)
    for i in range(3):
        for j in range(3):
            for k in range(3):
                c[i] += 0.5 * (dD[k][i, j] + dD[j][i, k] - dD[i][j, k]) * thd[j] * thd[k]

    def V(q):
        return -sum(arm.masses[j] * G @ _fk(q, arm)[1][j] for j in range(3))

    grav = np.array([(V(th + h * e) - V(th - h * e)) / (2 * h) for e in np.eye(3)])
    return c + grav


@pytest.mark.parametrize("arm", [robot1(), robot2()], ids=["robot1", "robot2"])
def test_eq5_inertia_and_bias_match_an_independent_lagrangian(arm):
    rng = np.random.default_rng(7)
    for _ in range(5):
        th, thd = rng.uniform(-3, 3, 3), rng.normal(size=3) * 2
        D, b = inertia_and_bias(th, thd, _arm_dict(arm), G)
        D, b = np.asarray(D), np.asarray(b).ravel()
        np.testing.assert_allclose(D, _D(th, arm), rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(b, _b(th, thd, arm), rtol=1e-6, atol=1e-7)


def test_table1_horizontal_arm_gravity_torque():
    arm = robot1()
    _, b = inertia_and_bias(np.zeros(3), np.zeros(3), _arm_dict(arm), G)
    m, l, c = arm.masses, arm.lengths, arm.com
    expected = 9.81 * (m[0] * c[0] + m[1] * (l[0] + c[1]) + m[2] * (l[0] + l[1] + c[2]))
    assert abs(float(np.asarray(b).ravel()[0]) - expected) < 1e-9


def test_plant_satisfies_newton_euler_for_ball_and_arms():
    sysm = System()
    ball = sysm.ball
    for seed in range(6):
        zeta, zd, tau, c = random_task_point(np.random.default_rng(seed))
        T = TaskSpaceModel(sysm, c, BRANCHES).terms(zeta, zd)
        qdd, cs = Plant(sysm, c).contact(T.q, T.q_dot, tau)
        q, qd = T.q, T.q_dot
        # Eq. (6): the ball
        np.testing.assert_allclose(ball.mass * qdd[6:8], cs.f1 + cs.f2 + ball.mass * G, atol=1e-8)

        def cross(a, b):
            return a[0] * b[1] - a[1] * b[0]

        moment = cross(cs.P1 - q[6:8], cs.f1) + cross(cs.P2 - q[6:8], cs.f2)
        assert abs(ball.I * qdd[8] - moment) < 1e-8
        # contact geometry: P_i = r_O - R n_i
        for i, P in ((0, cs.P1), (1, cs.P2)):
            phi = q[3 * i:3 * i + 3].sum()
            np.testing.assert_allclose(P, q[6:8] - ball.radius * np.array([np.cos(phi), np.sin(phi)]),
                                       atol=1e-12)
        # Eq. (5): each arm, the palm pushing with f_i on the ball feels -f_i at P_i
        for i, (arm, f, P) in enumerate(((sysm.arm1, cs.f1, cs.P1), (sysm.arm2, cs.f2, cs.P2))):
            th, thd = q[3 * i:3 * i + 3], qd[3 * i:3 * i + 3]
            joints, _ = _fk(th, arm)
            J = np.column_stack([[-(P - joints[k])[1], (P - joints[k])[0]] for k in range(3)])
            residual = _D(th, arm) @ qdd[3 * i:3 * i + 3] + _b(th, thd, arm) - (tau[3 * i:3 * i + 3] - J.T @ f)
            assert np.abs(residual).max() < 1e-5


@pytest.fixture(scope="module")
def lag_runs():
    src = InProcessPlanSource()
    base = replace(preset("paper"), duration=2.5)
    return (run(replace(base, feedforward_phi=False), src, progress=False).metrics,
            run(replace(base, feedforward_phi=True), src, progress=False).metrics)


def test_feedforward_of_planned_phi_rates_cuts_the_figure8_lag_tenfold(lag_runs):
    without, with_ff = lag_runs
    assert without["max_phi_error_after_1s_rad"] > 5e-3  # the lag of Figure 8 shows
    assert with_ff["max_phi_error_after_1s_rad"] * 10 <= without["max_phi_error_after_1s_rad"]


def test_paper_peak_errors_are_of_the_papers_order(lag_runs):
    """Figure 7: peaks of the order of mm, errors below 0.1 mm after 1 s."""
    m = lag_runs[0]
    assert 2e-4 < m["max_abs_error_x_m"] < 5e-3
    assert m["max_abs_error_y_m"] < 5e-3
    assert m["settle_time_s"] is not None and m["settle_time_s"] < 1.0
