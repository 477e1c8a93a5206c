"""MuJoCo as the plant: agreement with the rigid plant, slip from contact velocities, closed loop."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controller.control import NonlinearController, f1_e12_desired
from controller.mujoco_plant import MujocoPlant, initial_grasp, run_on_mujoco
from controller.plant import Plant
from controller.simulate import BRANCHES, preset, run
from controller.task_space import TaskSpaceModel


@pytest.fixture(scope="module")
def grasp():
    system, q0, tau0, _ = initial_grasp("paper")
    R = system.ball.radius
    c = -R * (q0[8] - np.array([q0[0:3].sum(), q0[3:6].sum()]))  # d_i = 0 at t = 0
    return system, q0, tau0, c


def _open_loop(plant, q0, tau0, n, amp):
    q, qd = q0.copy(), np.zeros(9)
    out = []
    for k in range(n):
        tau = tau0 + amp * np.sin(2 * np.pi * 2 * k * 1e-3) * np.array([1, .5, .2, -1, -.5, -.2])
        q, qd, _, cs = plant.step(k * 1e-3, q, qd, tau, 1e-3)
        out.append((q.copy(), cs))
    return out


def test_open_loop_torques_agree_with_rigid_plant(grasp):
    """Ball held by the planned grasp, 0.1 s of holding torques plus a 2 Hz wobble.

    MuJoCo's soft contacts (0.5 ms time constant) against the rigid rolling plant,
    measured: configurations 1.1e-5 [m, rad] apart after 0.1 s (ball 2.1e-6 m),
    normal forces 0.03 %, friction angles 1.6e-4 rad, contact coordinates on the
    palms (tactile, from MuJoCo's contacts) 5.0e-6 m (creep). Tolerances: 2x.
    """
    system, q0, tau0, c = grasp
    mj = _open_loop(MujocoPlant(system, c), q0, tau0, 100, 0.05)
    rigid = _open_loop(Plant(system, c), q0, tau0, 100, 0.05)
    assert max(np.max(np.abs(a[0] - b[0])) for a, b in zip(mj, rigid)) < 2.2e-5
    assert max(np.max(np.abs(a[0][6:8] - b[0][6:8])) for a, b in zip(mj, rigid)) < 4e-6
    for (_, a), (_, b) in zip(mj[5:], rigid[5:]):  # after the contacts have engaged (5 ms)
        np.testing.assert_allclose(a.normal, b.normal, rtol=7e-4)
        np.testing.assert_allclose(a.friction_angle, b.friction_angle, atol=3.2e-4)
        np.testing.assert_allclose(a.d, b.d, atol=1e-5)
    assert rigid[-1][1].normal.min() > 3.0  # the wobble keeps squeezing...
    assert max(abs(b.friction_angle).max() for _, b in rigid) < np.arctan(0.5)  # ...in the cone


def _holding(system, q0, c, squeeze):
    """Torques that hold the grasp at rest with f_cc = squeeze [N] (Eq. (38) with r'' = 0)."""
    ctrl = NonlinearController(TaskSpaceModel(system, c, BRANCHES))
    zeta = np.r_[q0[6:9], q0[0:3].sum(), q0[3:6].sum()]
    e12 = ctrl.model.terms(zeta, np.zeros(5)).e12
    y2 = f1_e12_desired(squeeze, system.ball.mass, np.zeros(2), np.asarray(system.gravity), e12)
    return ctrl.holding_torque(zeta, y2)


@pytest.mark.parametrize("squeeze, slips", [(1.0, True), (6.0, False)])
def test_slip_detected_when_squeeze_too_small(grasp, squeeze, slips):
    """A static hold squeezing 1 N: the forces leave the cone and MuJoCo's ball slides down."""
    system, q0, _, c = grasp
    tau = _holding(system, q0, c, squeeze)
    rigid = Plant(system, c)
    cs = rigid.contact(q0, np.zeros(9), tau)[1]
    assert (np.max(np.abs(cs.friction_angle)) > np.arctan(system.ball.mu)) == slips
    plant = MujocoPlant(system, c)
    out = _open_loop(plant, q0, tau, 30, 0.0)
    assert (plant.events.count("slip") > 0) == slips
    if slips:
        assert max(e.worst for e in plant.events.events if e.kind == "slip") > plant.slip_speed
        assert out[-1][0][7] < q0[7] - 1e-4  # the ball has dropped along the palms
    else:
        assert plant.max_slip_speed.max() < 1e-3


def test_closed_loop_paper_start_on_mujoco_without_slip():
    """The unchanged controller holds the ball in MuJoCo; with W/2 it slips, as on the rigid plant."""
    sc = replace(preset("paper"), duration=0.25)
    m = run_on_mujoco(sc).metrics
    assert m["plant"] == "mujoco"
    assert m["slip_events"] == 0 and m["separation_events"] == 0
    assert m["max_abs_error_x_m"] < 2e-3 and m["max_abs_error_y_m"] < 5e-3
    assert m["mujoco_max_penetration_m"] < 1e-6
    weight = 0.43 * 9.81
    low = run_on_mujoco(replace(sc, duration=0.05, initial_squeeze=weight / 2)).metrics
    rigid = run(replace(sc, duration=0.05, initial_squeeze=weight / 2), progress=False).metrics
    assert rigid["slip_events"] > 0  # the rigid plant flags the cone violation...
    assert low["slip_events"] > 0  # ...MuJoCo's contacts really slide
    assert low["mujoco_max_slip_speed1_m_s"] > 5e-3


def test_tactile_contacts_follow_mujoco_contacts():
    """Re-estimated contact constants (Section 2.3): c_i = d_i - R (phi_O - phi_i) every tick.

    d_i as MuJoCo's contacts put them on the palms at the last control instant.
    """
    import controller.simulate as sim
    from controller.mujoco_plant import Sensing, _mujoco_in_simulate

    sc = replace(preset("paper"), duration=0.3)
    with _mujoco_in_simulate(None, Sensing()) as made:
        res = sim.run(sc, progress=False)
    assert sim.Plant is Plant  # the adapter is undone
    z, d = res.traj["zeta"][-1], res.traj["d"][-1]
    c_expected = d - 0.11 * (z[2] - z[3:5])
    np.testing.assert_allclose(made["controller"].model.c, c_expected, atol=1e-12)
    c0 = res.traj["d"][0] - 0.11 * (res.traj["zeta"][0][2] - res.traj["zeta"][0][3:5])
    assert np.max(np.abs(c_expected - c0)) > 1e-7  # MuJoCo's contacts crept
    assert res.metrics["slip_events"] == 0


def test_impratio_stiffens_friction_against_creep(grasp):
    """Soft friction creeps under a static hold; impratio 10 cuts the creep about tenfold."""
    from controller.mjcf import ContactSettings

    system, q0, tau0, c = grasp
    creep = {}
    for imp in (1.0, 10.0):
        plant = MujocoPlant(system, c, settings=ContactSettings(impratio=imp))
        out = _open_loop(plant, q0, tau0, 100, 0.0)
        creep[imp] = np.abs(plant.residual(out[-1][0])[[1, 3]])  # rolling constraints C_t,i
        assert plant.events.count("slip") == 0
    assert np.all(creep[1.0] > 1e-6)  # measured 3.2e-6 m over 0.1 s
    assert np.all(creep[10.0] < 0.2 * creep[1.0])


def test_table1_tactile_sensors_and_pose_estimate_close_the_loop_on_mujoco():
    """Section 5.2's sensing on MuJoCo: the pose from encoders and quantised tactile readings.

    The estimate errs by the readings' quantisation (half a count of 5.1e-5 m on
    each palm, so at most that on the centre); the controller holds the ball on it.
    """
    from controller.mujoco_plant import Sensing
    from controller.sensing import TABLE1_TACTILE_GAIN, table1_sensors

    sc = replace(preset("paper"), duration=0.3)
    res = run_on_mujoco(sc, sensing=Sensing(sensors=table1_sensors(), estimate_pose=True))
    m = res.metrics
    assert m["pose_estimated"] and m["slip_events"] == 0 and m["separation_events"] == 0
    est, true = res.traj["zeta_estimated"], res.traj["zeta"]
    assert est.shape == true.shape and np.all(np.isnan(est[0]))  # t = 0: palms not yet read
    err = np.linalg.norm(est[1:, :2] - true[1:, :2], axis=1)
    assert 0 < err.max() <= max(TABLE1_TACTILE_GAIN) / 2 + 1e-6  # + soft-contact penetration
    np.testing.assert_allclose(est[1:, 3:], true[1:, 3:], atol=1e-12)  # palms from encoders
