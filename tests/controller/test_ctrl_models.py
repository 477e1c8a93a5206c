"""The plant (full coordinates, Eqs. (5)-(6) + rolling) against the task-space model (7)-(14)."""

from __future__ import annotations

import numpy as np
import pytest
from ctrl_helpers import BRANCHES, planned_phis, random_task_point

from controller.arms import System, link_clearance
from controller.plant import Plant
from controller.task_space import TaskSpaceModel


def _zeta_ddot(qdd):
    return np.r_[qdd[6:9], qdd[0:3].sum(), qdd[3:6].sum()]


@pytest.mark.parametrize("seed", range(20))
def test_eq7_eq12_task_space_matches_plant(system, seed):
    """f + g tau and a + b tau equal the plant's accelerations and contact forces (1e-8 rel)."""
    rng = np.random.default_rng(seed)
    zeta, zd, tau, c = random_task_point(rng)
    model = TaskSpaceModel(system, c, BRANCHES)
    T = model.terms(zeta, zd)
    plant = Plant(system, c)
    assert np.max(np.abs(plant.residual(T.q))) < 1e-14
    assert np.max(np.abs(plant.constraint_jacobian(T.q) @ T.q_dot)) < 1e-13
    qdd, cs = plant.contact(T.q, T.q_dot, tau)
    zdd_plant = _zeta_ddot(qdd)
    zdd_model = T.f + T.g @ tau  # Eq. (7)
    scale = max(np.max(np.abs(zdd_plant)), 1.0)
    assert np.max(np.abs(zdd_model - zdd_plant)) / scale < 1e-8
    for F_model, F_plant in ((T.a + T.b @ tau, cs.f1), (T.a2 + T.b2 @ tau, cs.f2)):
        assert np.max(np.abs(F_model - F_plant)) / max(np.max(np.abs(F_plant)), 1.0) < 1e-8


def test_constraint_jacobian_matches_finite_differences(system):
    rng = np.random.default_rng(1)
    zeta, _, _, c = random_task_point(rng)
    plant = Plant(system, c)
    q = TaskSpaceModel(system, c, BRANCHES).q(zeta) + rng.normal(size=9) * 1e-3
    A = plant.constraint_jacobian(q)
    h = 1e-6
    A_fd = np.column_stack([(plant.residual(q + h * e) - plant.residual(q - h * e)) / (2 * h)
                            for e in np.eye(9)])
    np.testing.assert_allclose(A, A_fd, atol=1e-8)


def test_section_2_3_rolling_means_no_slip_velocity(system):
    """On A q_dot = 0 the object's and the palm's material points at P_i move together."""
    rng = np.random.default_rng(2)
    zeta, zd, _, c = random_task_point(rng)
    model = TaskSpaceModel(system, c, BRANCHES)
    T = model.terms(zeta, zd)
    plant = Plant(system, c)
    _, cs = plant.contact(T.q, T.q_dot, np.zeros(6))
    from controller.arms import _arm_dict, palm_frame

    h = 1e-6
    for i, (arm, P, d) in enumerate(((system.arm1, cs.P1, cs.d[0]), (system.arm2, cs.P2, cs.d[1]))):
        th = T.q[3 * i:3 * i + 3]
        thd = T.q_dot[3 * i:3 * i + 3]

        def palm_point(theta, arm=arm, d=d):
            E, _n, t, _ = palm_frame([float(x) for x in theta], _arm_dict(arm))
            return np.array([float(E[0] + d * t[0]), float(E[1] + d * t[1])])

        v_palm = (palm_point(th + h * thd) - palm_point(th - h * thd)) / (2 * h)
        rO, w = T.q[6:8], T.q_dot[8]
        rel = P - rO
        v_obj = T.q_dot[6:8] + w * np.array([-rel[1], rel[0]])
        np.testing.assert_allclose(v_obj, v_palm, atol=1e-8)


def test_energy_conserved_without_gravity_and_torque():
    """Gravity off, tau = 0: total energy constant to 1e-6 relative over 2 s (RK4, 1 kHz)."""
    system = System(gravity=(0.0, 0.0))
    rng = np.random.default_rng(3)
    zeta, zd, _, c = random_task_point(rng)
    T = TaskSpaceModel(system, c, BRANCHES).terms(zeta, zd * 0.5)
    plant = Plant(system, c)
    q, qd = T.q, T.q_dot
    E0 = plant.energy(q, qd)
    Es = []
    for k in range(2000):
        q, qd, _, _ = plant.advance(k * 1e-3, q, qd, np.zeros(6), 1e-3)
        Es.append(plant.energy(q, qd))
    assert E0 > 1e-3
    assert np.max(np.abs(np.array(Es) - E0)) / E0 < 1e-6
    assert plant.max_drift < 1e-9


def test_elbow_branches_clear_the_ball(system):
    """Links 1 and 2 keep clear of the ball over the paper's x range with branches (-1, +1)."""
    ph1, ph2 = planned_phis()
    worst = np.inf
    for x in np.linspace(0.0, 0.4, 21):
        zeta = np.array([x, 0.3, 0.0, ph1, ph2])
        c = -system.ball.radius * (zeta[2] - zeta[3:5])
        q = TaskSpaceModel(system, c, BRANCHES).q(zeta)
        for k, arm in enumerate((system.arm1, system.arm2)):
            worst = min(worst, link_clearance(q[3 * k:3 * k + 3], arm, zeta[:2], 0.11))
    assert worst > 0.03
