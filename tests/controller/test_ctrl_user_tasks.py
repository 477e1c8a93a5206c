"""Users' own tasks end to end: sampled paths, f_cc ramps, external wrenches, refusals.

Each task is planned by the real planner and simulated in closed loop (1.5 s at
1 kHz from a 100 Hz plan): the tracking error after 1 s stays below 0.1 mm, no
contact slips or separates, and Newton's law for the ball holds on the logged
columns of trajectory.csv with the external wrench included (Eq. (6)).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import planner
from controller.errors import PlanRefused
from controller.output import columns
from controller.simulate import PAPER_REQUEST, simulate

RATE = 100.0  # [Hz] the users' samples
T = 1.6  # [s] plan span; runs of 1.5 s
W = 2 * np.pi / 2.0  # [rad/s] one loop in 2 s


def _samples(x, y):
    t = np.arange(round(T * RATE) + 1) / RATE
    return {"kind": "samples", "t": t.tolist(), "x": x(t).tolist(), "y": y(t).tolist(),
            "phi": [0.0] * len(t)}


def _request(**over):
    req = copy.deepcopy(PAPER_REQUEST)
    req["trajectory"] = {"kind": "sinusoid", "duration": T, "rate": RATE}
    req.update(over)
    return req


TASKS = {
    "circle": _request(trajectory=_samples(lambda t: 0.2 + 0.03 * np.sin(W * t),
                                           lambda t: 0.3 + 0.03 * (1 - np.cos(W * t)))),
    "figure_eight": _request(trajectory=_samples(lambda t: 0.2 + 0.04 * np.sin(W * t),
                                                 lambda t: 0.3 + 0.02 * np.sin(2 * W * t))),
    "f_cc_ramp": _request(critical_force=np.linspace(10.0, 14.0, int(T * RATE) + 1).tolist()),
    "constant_wrench": _request(external_wrench=[0.8, -1.5, 0.004]),
    # per sample: the controller feeds W' forward (without it: 0.21 mm after 1 s)
    "varying_wrench": _request(external_wrench=[
        [0.5 * np.sin(2 * np.pi * s), -1.0, 0.0] for s in np.arange(int(T * RATE) + 1) / RATE]),
}


#: A load turning at 1 Hz turns the planned palms fast: without their rates fed forward
#: the palms lag by 0.14 rad and f_cc sits 0.12 N low (with them: 4e-4 rad, 0.003 N).
FEEDFORWARD = {"varying_wrench"}


@pytest.fixture(scope="module", params=list(TASKS))
def task_run(request):
    name = request.param
    return name, simulate({"request": TASKS[name], "duration": 1.5,
                           "feedforward_phi": name in FEEDFORWARD})


def test_user_task_tracks_to_0_1_mm_after_1s_without_slip(task_run):
    name, r = task_run
    m = r.metrics
    assert m["max_abs_error_after_1s_x_m"] < 1e-4, name
    assert m["max_abs_error_after_1s_y_m"] < 1e-4, name
    assert m["slip_events"] == 0 and m["separation_events"] == 0, name
    assert m["max_friction_angle_rad"] < np.arctan(0.5)
    # the log spans the whole run, last instant included
    assert r.traj["t"][-1] == pytest.approx(1.5)


def test_eq6_newton_for_the_ball_on_the_logged_columns(task_run):
    """m a = f_1 + f_2 + m g + w_f and I phi'' = rho_1 x f_1 + rho_2 x f_2 + w_m, from the
    columns of trajectory.csv (contacts at P_i = r_O - R n(phi_i))."""
    name, r = task_run
    c = columns(r.traj)
    m, R, g = 0.43, 0.11, -9.81
    inertia = 2.0 / 3.0 * m * R**2
    fx = c["f1_x"] + c["f2_x"] + c["wrench_fx"]
    fy = c["f1_y"] + c["f2_y"] + m * g + c["wrench_fy"]
    np.testing.assert_allclose(m * c["x_ddot"], fx, atol=1e-7)
    np.testing.assert_allclose(m * c["y_ddot"], fy, atol=1e-7)
    moment = c["wrench_m"].copy()
    for i in (1, 2):
        rho = -R * np.column_stack([np.cos(c[f"phi{i}"]), np.sin(c[f"phi{i}"])])
        moment += rho[:, 0] * c[f"f{i}_y"] - rho[:, 1] * c[f"f{i}_x"]
    np.testing.assert_allclose(inertia * c["phi_o_ddot"], moment, atol=1e-8)
    wrench = np.asarray(TASKS[name]["external_wrench"], dtype=float)
    at_samples = slice(None, None, 10)  # the 100 Hz samples among the 1 kHz rows
    if wrench.ndim == 1:
        np.testing.assert_allclose(c["wrench_fx"], wrench[0])  # the plan's wrench acted
        np.testing.assert_allclose(c["wrench_m"], wrench[2])
    else:
        np.testing.assert_allclose(c["wrench_fx"][at_samples], wrench[:151, 0], atol=1e-12)
        assert np.ptp(c["wrench_fx"]) > 0.9


def test_f_cc_follows_its_set_point_after_1s(task_run):
    """Within 0.05 N after the transient, on the per-sample ramp (10 -> 14 N) as on the
    constant set-points. What is left (0.03 N) is the paper's loop: without phi
    feed-forward the rate of y2_d omits e12's turn (0.003 N with it, measured)."""
    name, r = task_run
    late = r.traj["t"] >= 1.0
    if name == "f_cc_ramp":
        assert np.ptp(r.traj["f_cc_d"][late]) > 0.5  # the set-point moves
    assert np.abs(r.traj["f_cc"][late] - r.traj["f_cc_d"][late]).max() < 0.05


def test_100hz_plan_is_interpolated_not_held():
    """A 100 Hz plan drives the 1 kHz loop as well as a 1 kHz plan (no staircase): the
    error after 1 s is that of the paper's 1 kHz plan, 9 um, not the 0.39 mm step of a hold."""
    coarse = simulate({"request": _request(), "duration": 1.5}).metrics
    assert coarse["max_abs_error_after_1s_x_m"] < 2e-5
    assert coarse["max_abs_error_after_1s_y_m"] < 2e-5


# ------------------------------------------------------------------ plans the arms refuse

REFUSALS = {
    # ball 0.6 m up: arm 1's wrist 0.2 m beyond its reach
    "unreachable": (_request(trajectory={"kind": "sinusoid", "y": 0.6, "duration": 1.0,
                                         "rate": RATE}), "unreachable", "arm 1 reach"),
    # arm 1's joint 1 needs 6.77 N m on the paper's path
    "torque_limit": (_request(robots={"arm1": {**planner.PlanRequest().robots.arm1.model_dump(),
                                               "torque_limits": [6.0, 5.0, 5.0]}}),
                     "torque_limit", "arm 1 torque limit"),
    # ball centre 0.1 m above arm 1's base: link 1 runs through the ball
    "collision": (_request(trajectory={"kind": "sinusoid", "y": 0.1, "duration": 1.0,
                                       "rate": RATE}), "collision", "arm 1 link clearance"),
}


@pytest.mark.parametrize("name", list(REFUSALS))
def test_plan_the_arms_cannot_realise_is_not_optimal_and_names_sample_and_arm(name):
    req, status, constraint = REFUSALS[name]
    plan = planner.plan(req)
    assert plan.status.value == status
    assert status in set(plan.sample_status.tolist())
    d = plan.diagnosis
    assert d.constraint == constraint and d.contact == 0 and d.violation > 0
    assert d.sample is not None and plan.sample_status[d.sample] == status
    assert f"sample {d.sample}" in d.message and "arm 1" in d.message
    assert any(w.startswith(status) for w in plan.warnings)
    with pytest.raises(PlanRefused) as exc:
        simulate({"request": req, "duration": 0.1})
    assert "\n" not in str(exc.value) and status in str(exc.value)


def test_torque_limit_names_joint_and_excess():
    req, _, _ = REFUSALS["torque_limit"]
    plan = planner.plan(req)
    tau = plan.array("tau1")
    over = np.abs(tau) - np.array([6.0, 5.0, 5.0])
    i = plan.diagnosis.sample
    assert over[i].max() == pytest.approx(plan.diagnosis.violation)
    assert "joint 1" in plan.diagnosis.message
    bad = plan.sample_status == "torque_limit"
    np.testing.assert_array_equal(bad, over.max(axis=1) > 0)


# ------------------------------------------------------------- planned vs simulated torques


@pytest.fixture(scope="module")
def paper_runs():
    base = {"base": "paper", "duration": 2.0}
    return (simulate({**base, "feedforward_phi": False}),
            simulate({**base, "feedforward_phi": True}))


def test_planned_torques_agree_with_the_simulators_after_the_transient(paper_runs):
    """Eq. (5) inverse dynamics of the plan against the torques the closed loop applies.

    Without phi feed-forward (the paper's loop) the palms lag the plan by up to 0.023 rad
    (Figure 8), the arms sit in a slightly different configuration, and the torques differ
    by about 0.1 N m of 6.8 N m (1.5 %); with the planned phi rates fed forward the lag
    and the difference both shrink. What is left is the controller's own correction of
    the residual tracking error.
    """
    without, with_ff = (r.metrics for r in paper_runs)
    peak = without["max_abs_planned_torque_n_m"]
    assert 6.0 < peak < 7.5
    assert without["max_torque_deviation_from_plan_after_1s_n_m"] < 0.02 * peak
    assert with_ff["max_torque_deviation_from_plan_after_1s_n_m"] < \
        0.5 * without["max_torque_deviation_from_plan_after_1s_n_m"]


def test_planned_joint_angles_are_the_simulators_initial_configuration(paper_runs):
    r = paper_runs[0]
    plan = planner.plan(r.scenario.request)
    np.testing.assert_allclose(r.traj["q"][0, :3], plan.array("theta1")[0], atol=1e-12)
    np.testing.assert_allclose(r.traj["q"][0, 3:6], plan.array("theta2")[0], atol=1e-12)


# ------------------------------------------------------------------------- the Python API


def test_python_api_steps_the_plant_and_takes_a_users_controller():
    """The README's example: step the plant by hand, then a controller of one's own."""
    from controller.simulate import preset, setup

    s = setup(preset("paper"))
    hold = s.controller.tau.copy()  # the torques that hold the ball at rest at t = 0
    state = s.state
    for _ in range(50):
        state = s.plant.step(state, hold, 1e-3)
    assert state.t == pytest.approx(0.05)
    # holding torques keep the ball where it started (the plan starts at rest)
    np.testing.assert_allclose(state.q[6:8], s.state.q[6:8], atol=1e-9)
    assert state.contact.f_cc == pytest.approx(0.75 * 0.43 * 9.81, rel=1e-6)
    seen = []

    def mine(obs):
        seen.append(obs.t)
        return hold

    r = simulate("paper", duration=0.1, controller=mine)
    assert len(seen) == 101 and r.metrics["slip_events"] == 0
    # the plan moves off, the held ball does not: the error grows as the plan's x
    assert r.metrics["max_abs_error_x_m"] == pytest.approx(
        np.abs(r.traj["zeta_d"][:, 0] - r.traj["zeta_d"][0, 0]).max(), rel=1e-3)


def test_starting_on_the_plan_removes_the_start_up_transient():
    """A path that starts moving, begun at rest (the paper's start), costs an 8 mm
    transient; ``start: on_plan`` begins with the plan's velocity and the torques of its
    acceleration (Eqs. (7)-(8)), and the error stays in the micrometres throughout."""
    m = simulate({"request": TASKS["circle"], "duration": 1.0, "start": "on_plan"}).metrics
    assert m["max_abs_error_x_m"] < 1e-5 and m["max_abs_error_y_m"] < 1e-5
    assert m["slip_events"] == 0
