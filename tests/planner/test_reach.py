"""The arms along a plan (planner.reach, planner.arms): kinematics, Eq. (5) torques, checks."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import planner
from planner import arms, grasp
from planner.models import PlanRequest


def _fk_palm(theta, arm):
    E, n, t, phi = arms.palm_frame(theta.T, arm.as_dict())
    return np.column_stack(E), np.column_stack(n), np.column_stack(t), phi


@pytest.mark.parametrize("which", [1, 2])
def test_planned_joint_angles_put_the_palm_on_the_contact(paper_plan, which):
    """Forward kinematics of theta_i: phi_i = sum theta_i (Section 2.3), the contact
    P_i lies on the palm line, and the palm started with the contact at its centre."""
    arm = (arms.robot1, arms.robot2)[which - 1]()
    theta = paper_plan.array(f"theta{which}")
    E, n, t, phi = _fk_palm(theta, arm)
    np.testing.assert_allclose(phi, paper_plan.array(f"phi{which}"), atol=1e-12)
    P = paper_plan.array(f"contact{which}")
    np.testing.assert_allclose(np.einsum("ij,ij->i", P - E, n), 0.0, atol=1e-12)
    d = np.einsum("ij,ij->i", P - E, t)
    assert abs(d[0]) < 1e-12
    # rolling on a disc: d_i = R (phi_O - phi_i) + c_i (Section 2.3)
    phi_o = paper_plan.array("pose")[:, 2]
    np.testing.assert_allclose(d - d[0], -0.11 * ((phi - phi[0]) - (phi_o - phi_o[0])),
                               atol=1e-12)


@pytest.mark.parametrize("which", [1, 2])
def test_planned_joint_rates_are_the_derivatives_of_the_angles(paper_plan, which):
    t = paper_plan.array("t")
    th = paper_plan.array(f"theta{which}")
    thd = paper_plan.array(f"theta{which}_dot")
    thdd = paper_plan.array(f"theta{which}_ddot")
    np.testing.assert_allclose(thd[1:-1], np.gradient(th, t, axis=0)[1:-1], atol=5e-6)  # O(dt^2)
    np.testing.assert_allclose(thdd[1:-1], np.gradient(thd, t, axis=0)[1:-1], atol=5e-5)
    assert np.abs(thd).max() > 0.1  # the arms move


def test_eq5_torque_of_a_palm_force_is_the_jacobian_transpose():
    """tau(theta, 0, 0, g = 0, f at P) = J_P' f: virtual work of the force at the point of
    link 3 at P, by finite differences of that material point."""
    rng = np.random.default_rng(3)
    arm = arms.robot1().as_dict()
    for _ in range(5):
        th = rng.uniform(-2, 2, 3)
        f = rng.normal(size=2) * 5
        E, _n, t, _phi = arms.palm_frame(th, arm)
        d = rng.uniform(-0.05, 0.05)
        P = np.add(E, d * np.asarray(t))
        tau = np.array(arms.inverse_dynamics(th, np.zeros(3), np.zeros(3), arm, (0.0, 0.0),
                                             force=tuple(f), point=tuple(P)))

        def point(q, d=d):
            E2, _, t2, _ = arms.palm_frame(q, arm)
            return np.add(E2, d * np.asarray(t2))

        h = 1e-6
        J = np.column_stack([(point(th + h * e) - point(th - h * e)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(tau, J.T @ f, atol=1e-8)


def test_paper_arms_torques_and_margins(paper_plan):
    """The paper's path needs at most 6.77 N m (arm 1, joint 1), stays inside reach by
    6 cm and keeps links 1-2 at least 6.3 cm from the ball."""
    tau = np.abs(np.r_[paper_plan.array("tau1"), paper_plan.array("tau2")])
    assert 6.5 < tau.max() < 7.0
    assert min(paper_plan.array("reach_margin1").min(),
               paper_plan.array("reach_margin2").min()) > 0.05
    assert min(paper_plan.array("link_clearance1").min(),
               paper_plan.array("link_clearance2").min()) > 0.05


def test_static_holding_torque_balances_gravity_and_the_palm_force(paper_request):
    """At rest, tau_i = gravity torque + J' f_i: against a Newton-Euler statics of the arm
    written here (moments of each link's weight and of -f_i about each joint)."""
    req = copy.deepcopy(paper_request)
    req["trajectory"] = {"kind": "sinusoid", "amplitude": 0.0, "x_init": 0.2,
                         "duration": 0.05, "rate": 100.0}
    plan = planner.plan(req)
    arm = arms.robot1()
    th = plan.array("theta1")[0]
    f = plan.array("f1")[0]
    P = plan.array("contact1")[0]
    pts = np.array(arms.joint_points(th, arm.as_dict()))
    coms, _ = arms.link_coms(th, arm.as_dict())
    g = np.array([0.0, -9.81])
    expect = np.zeros(3)
    for k in range(3):  # torque at joint k carries everything distal to it
        for j in range(k, 3):
            r = np.asarray(coms[j]) - pts[k]
            expect[k] -= r[0] * arm.masses[j] * g[1] - r[1] * arm.masses[j] * g[0]
        r = P - pts[k]
        expect[k] += r[0] * f[1] - r[1] * f[0]
    np.testing.assert_allclose(plan.array("tau1")[0], expect, atol=1e-9)


def test_ellipse_plan_carries_arm_columns_that_close_the_chain(paper_request):
    req = copy.deepcopy(paper_request)
    req["object"] = {"shape": {"kind": "ellipse", "semi_axes": [0.12, 0.09]}, "mass": 0.43}
    req["trajectory"].update(duration=1.0, rate=200.0)
    plan = planner.plan(req)
    arm = arms.robot2()
    E, n, _t, _phi = _fk_palm(plan.array("theta2"), arm)
    P = plan.array("contact2")
    np.testing.assert_allclose(np.einsum("ij,ij->i", P - E, n), 0.0, atol=1e-10)
    tt = plan.array("t")
    np.testing.assert_allclose(plan.array("theta2_dot")[2:-2],
                               np.gradient(plan.array("theta2"), tt, axis=0)[2:-2], atol=1e-3)


def test_joint_limits_flag_the_first_sample_outside(paper_request):
    req = copy.deepcopy(paper_request)
    req["trajectory"].update(duration=1.0, rate=100.0)
    rob = PlanRequest().robots.model_dump()
    rob["arm2"]["joint_limits"] = [[-3.0, 3.0], [-3.0, 3.0], [-0.5, 0.0]]
    req["robots"] = rob
    plan = planner.plan(req)
    th3 = plan.array("theta2")[:, 2]
    bad = th3 > 0.0
    assert bad.any() and plan.status.value == "joint_limit"
    np.testing.assert_array_equal(plan.sample_status == "joint_limit", bad)
    assert plan.diagnosis.contact == 1 and "arm 2 joint 3" in plan.diagnosis.message


def test_without_robots_the_plan_has_no_arm_columns(paper_request):
    req = copy.deepcopy(paper_request)
    req["trajectory"].update(duration=0.1, rate=100.0)
    req["robots"] = None
    plan = planner.plan(req)
    assert plan.theta1 is None and plan.tau2 is None and plan.status.value == "optimal"


def test_warnings_name_force_closure_and_infeasible_samples():
    req = {"friction_coefficient": 0.1, "critical_force": 1.0,
           "trajectory": {"kind": "sinusoid", "amplitude": 0.0, "x_init": 0.2,
                          "duration": 0.05, "rate": 100.0}}
    plan = planner.plan(req)
    assert any(w.startswith("force_closure: Eq. (17) fails at 6 of 6") for w in plan.warnings)


def test_at_rest_end_condition_contradicting_the_samples_is_warned():
    t = np.linspace(0, 1, 21)
    traj = {"kind": "samples", "t": t.tolist(), "x": (0.2 + 0.05 * t).tolist(),
            "y": [0.3] * 21, "phi": [0.0] * 21, "end_condition": "at-rest"}
    plan = planner.plan({"trajectory": traj})
    assert any("end_condition" in w and "start" in w for w in plan.warnings)
    traj["end_condition"] = "not-a-knot"
    assert not any("end_condition" in w for w in planner.plan({"trajectory": traj}).warnings)


def test_grasp_formulas_on_known_forces():
    """Eqs. (18)-(20) and (38) on numbers worked by hand."""
    e = grasp.e12(np.array([0.0, 0.0]), np.array([2.0, 0.0]))
    f1, f2 = np.array([7.0, 3.0]), np.array([-4.0, 2.0])
    assert grasp.critical_force(f1, f2, e) == 4.0  # min(7, 4), Eq. (19)
    a, b = f1 @ e, f2 @ e
    assert grasp.critical_force(f1, f2, e) == 0.5 * (a - b - abs(a + b))  # Eq. (20)
    assert grasp.interaction_force(f1, f2, e) == 11.0  # Eq. (18)
    # Eq. (38): s = f_r.e12 = 3 > 0, so f_1.e12 = f_cc + s; s < 0 leaves f_cc
    assert grasp.f1_e12_setpoint(4.0, np.array([3.0, 5.0]), e) == 7.0
    assert grasp.f1_e12_setpoint(4.0, np.array([-3.0, 5.0]), e) == 4.0
    # and Eq. (37) holds for the forces themselves: f_1.e12 = f_cc + (|s| + s)/2
    s = (f1 + f2) @ e
    assert grasp.f1_e12_setpoint(grasp.critical_force(f1, f2, e), f1 + f2, e) == f1 @ e
    assert s == 3.0
    ang = grasp.friction_angles(np.array([1.0, 1.0]), np.array([1.0, 0.0]))
    assert ang == pytest.approx(np.pi / 4)
