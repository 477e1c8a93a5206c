"""MuJoCo as the plant: agreement with the rigid plant, slip from contact velocities, closed loop."""

from __future__ import annotations

import numpy as np
import pytest

from controller.control import NonlinearController
from controller.errors import ScenarioError
from controller.mjcf_cli import initial_grasp
from controller.mujoco_plant import MujocoPlant
from controller.plant import Plant
from controller.sensing import contact_coordinates
from controller.simulate import make_scenario, preset, simulate
from controller.task_space import TaskSpaceModel
from planner import grasp as grasp_formulas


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
        q, qd, _, cs = plant.advance(k * 1e-3, q, qd, tau, 1e-3)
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
    ctrl = NonlinearController(TaskSpaceModel(system, c, system.elbows))
    zeta = np.r_[q0[6:9], q0[0:3].sum(), q0[3:6].sum()]
    e12 = ctrl.model.terms(zeta, np.zeros(5)).e12
    f_r = grasp_formulas.resultant_force(system.ball.mass, np.zeros(2), np.asarray(system.gravity),
                                         np.zeros(2))  # Eq. (29) at rest
    y2 = float(grasp_formulas.f1_e12_setpoint(squeeze, f_r, e12))  # Eq. (38)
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
    sc = make_scenario(preset("paper"), duration=0.25, plant="mujoco", tactile_sensing="off")
    m = simulate(sc).metrics
    assert m["plant"] == "mujoco" and m["tactile_sensing"] == "off"
    assert m["slip_events"] == 0 and m["separation_events"] == 0
    assert m["max_abs_error_x_m"] < 2e-3 and m["max_abs_error_y_m"] < 5e-3
    assert m["mujoco_max_penetration_m"] < 1e-6
    weight = 0.43 * 9.81
    low = simulate(sc, duration=0.05, initial_squeeze=weight / 2).metrics
    rigid = simulate(sc, duration=0.05, initial_squeeze=weight / 2, plant="rigid").metrics
    assert rigid["slip_events"] > 0  # the rigid plant flags the cone violation...
    assert low["slip_events"] > 0  # ...MuJoCo's contacts really slide
    assert low["mujoco_max_slip_speed1_m_s"] > 5e-3


def test_tactile_readings_are_mujocos_contacts_and_the_pose_follows_them(grasp):
    """The tactile reading t_i . (r_O - E_i) is where MuJoCo puts the contact on the palm;
    with exact readings the estimated pose is the true one and the contacts creep."""
    system, q0, tau0, c = grasp
    plant = MujocoPlant(system, c)
    out = _open_loop(plant, q0, tau0, 20, 0.05)
    d_geom = contact_coordinates(out[-1][0], (system.arm1, system.arm2))
    np.testing.assert_allclose(plant.tactile(), d_geom, atol=1e-9)  # MuJoCo's contact points
    res = simulate("paper", duration=0.3, plant="mujoco", tactile_sensing="exact")
    est, true = res.traj["zeta_estimated"], res.traj["zeta"]
    np.testing.assert_allclose(est[:, :2], true[:, :2], atol=2e-7)  # penetration only
    np.testing.assert_allclose(est[:, 3:], true[:, 3:], atol=1e-12)  # palms from encoders
    z, d = true[-1], res.traj["d"][-1]
    c_now = d - 0.11 * (z[2] - z[3:5])
    c0 = res.traj["d"][0] - 0.11 * (true[0][2] - true[0][3:5])
    assert np.max(np.abs(c_now - c0)) > 1e-7  # MuJoCo's contacts crept; the readings follow
    assert res.metrics["slip_events"] == 0


def test_external_wrench_acts_on_the_ball_as_in_the_rigid_plant(grasp):
    """W of Eq. (6) on MuJoCo's ball (xfrc_applied) moves it as the rigid plant's does.

    Measured over 50 ms of holding torques: the wrench moves the ball 3.1e-4 m and turns
    it 2.7e-4 rad (x 1.4e-4, y 3.1e-4 m); MuJoCo and the rigid plant agree to 5.8e-7 m and 1.8e-6 rad (2x here).
    """
    system, q0, tau0, c = grasp
    w = np.array([0.5, 0.5, 0.002])  # inside the cones (a larger one slips, 1.5 N down)
    mp = MujocoPlant(system, c, wrench=w)
    mj = _open_loop(mp, q0, tau0, 50, 0.0)
    rigid = _open_loop(Plant(system, c, wrench=w), q0, tau0, 50, 0.0)
    free = _open_loop(Plant(system, c), q0, tau0, 50, 0.0)
    moved = np.abs(rigid[-1][0][6:9] - free[-1][0][6:9])
    assert np.all(moved > 1e-4)  # the wrench moves and turns the held ball
    assert np.max(np.abs(mj[-1][0][6:8] - rigid[-1][0][6:8])) < 1.2e-6
    assert abs(mj[-1][0][8] - rigid[-1][0][8]) < 3.6e-6
    assert mp.events.count("slip") == 0


def test_mujocos_default_softness_is_refused_in_one_line():
    with pytest.raises(ScenarioError) as exc:
        make_scenario(plant="mujoco", mujoco={"time_constant": 0.02})
    assert str(exc.value) == ("mujoco: time_constant = 0.02 s is too soft to hold a rolling "
                              "contact: need <= 0.0005 s (MuJoCo's default is 0.02 s)")
    with pytest.raises(ScenarioError, match="control_rate: the control period 1/3000 s"):
        make_scenario(plant="mujoco", control_rate=3000.0)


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
    """Section 5.2's sensing on MuJoCo (its default): the pose from encoders and quantised
    tactile readings. The estimate errs by the readings' quantisation (half a count of
    5.1e-5 m on each palm, so at most that on the centre); the controller holds the ball.
    """
    from controller.sensing import TABLE1_TACTILE_GAIN

    res = simulate("paper", duration=0.3, plant="mujoco")
    m = res.metrics
    assert m["tactile_sensing"] == "table1"
    assert m["slip_events"] == 0 and m["separation_events"] == 0
    est, true = res.traj["zeta_estimated"], res.traj["zeta"]
    assert est.shape == true.shape
    err = np.linalg.norm(est[:, :2] - true[:, :2], axis=1)
    assert 0 < err.max() <= max(TABLE1_TACTILE_GAIN) / 2 + 1e-6  # + soft-contact penetration
    np.testing.assert_allclose(est[:, 3:], true[:, 3:], atol=1e-12)  # palms from encoders
