"""Figures of merit of a run (metrics.json): tracking, force, contacts, torques, Eq. (45)."""

from __future__ import annotations

from typing import Any

import numpy as np

from controller.arms import System, link_clearances
from controller.plant import Plant
from controller.scenario import Scenario
from planner import grasp


def eq45_check(traj, true: System, est: System) -> dict[str, np.ndarray]:
    """Appendix A: |e_cc| <= |e_1| + m_O |e_r| |e12| + |e_w| + |dm_O| |r_t^d''| |e12|, Eq. (45).

    w_f = m_O g + (the external force) and w_f^d = m_O^d g + (the same force, which the
    controller's model takes from the plan): e_w = (m_O^d - m_O) g . e12.
    """
    g = np.asarray(true.gravity)
    m, md = true.ball.mass, est.ball.mass
    e12 = traj["e12"]
    rdd = traj["qdd"][:, 6:8]
    rdd_d = traj["zeta_d_ddot"][:, :2]
    f1 = traj["f1"]
    w_ext = traj["wrench"][:, :2] if "wrench" in traj else np.zeros_like(rdd)
    f1d = grasp.f1_e12_setpoint(traj["f_cc_d"], grasp.resultant_force(md, rdd_d, g, w_ext),
                                e12)  # Eq. (38)
    e_cc = traj["f_cc_d"] - traj["f_cc"]  # Eq. (39)
    e_1 = f1d - np.einsum("ij,ij->i", f1, e12)  # Eq. (40)
    e_r = rdd_d - rdd  # Eq. (41)
    e_w = (md - m) * (e12 @ g)  # Eq. (42)
    bound = (np.abs(e_1) + m * np.linalg.norm(e_r, axis=1) + np.abs(e_w)
             + abs(md - m) * np.linalg.norm(rdd_d, axis=1))  # Eq. (45)
    return {"e_cc": e_cc, "bound": bound, "e_1": e_1}


def time_constant(t: np.ndarray, y: np.ndarray, target: float) -> float:
    """Time to cover 63.2 % of the way from y[0] to ``target``, from either side [s].

    nan if the target equals the start or is never approached that far.
    """
    span = target - y[0]
    if abs(span) < 1e-12:
        return float("nan")
    reached = np.flatnonzero((y - y[0]) / span >= 1.0 - np.exp(-1.0))
    return float(t[reached[0]] - t[0]) if len(reached) else float("nan")


def compute_metrics(traj, plant: Plant, true: System, est: System, sc: Scenario, wall: float,
                    squeeze: float, model_errors: dict, plan=None,
                    warnings: list[str] | None = None) -> dict[str, Any]:
    """The metrics of a run; see the README's simulation section for each key."""
    t = traj["t"]
    t_rel = t - t[0]
    err = traj["zeta"] - traj["zeta_d"]
    err[:, 2:] = (err[:, 2:] + np.pi) % (2 * np.pi) - np.pi
    late = t_rel >= 1.0
    ex, ey = np.abs(err[:, 0]), np.abs(err[:, 1])
    big = np.nonzero((ex >= 1e-4) | (ey >= 1e-4))[0]
    settle = 0.0 if len(big) == 0 else float(t_rel[min(big[-1] + 1, len(t) - 1)])
    if len(big) and big[-1] == len(t) - 1:
        settle = float("nan")
    fcc = traj["f_cc"]
    f_target = traj["f_cc_d"][0]
    tc = time_constant(t, fcc, f_target)
    fa = np.abs(traj["friction_angle"])
    check = eq45_check(traj, true, est)
    clear = np.inf  # clearance of links 1-2 to the ball, every 10 ms
    qs = np.asarray(traj["q"])[::10]
    if len(qs):
        for j, arm in enumerate((true.arm1, true.arm2)):
            gaps = link_clearances(qs[:, 3 * j:3 * j + 3], arm, qs[:, 6:8], true.ball.radius)
            clear = min(clear, float(gaps.min()))
    dtau = traj["tau_applied"] - traj["tau_planned"]
    events = [e.as_dict() for e in plant.events.events]
    sim_t = float(t_rel[-1]) if len(t) else 0.0
    status = np.asarray(getattr(plan, "sample_status", []))

    def mx(a):
        return float(np.max(a)) if len(a) else float("nan")

    extra: dict[str, Any] = {"plant": sc.plant, "tactile_sensing": sc.tactile}
    if "zeta_estimated" in traj:  # Section 5.2: the estimated pose against the true one
        e_est = np.abs(traj["zeta_estimated"][:, :2] - traj["zeta"][:, :2])
        d_est = traj["zeta_estimated"] - traj["zeta_d"]
        extra.update({
            "max_abs_estimate_error_after_1s_x_m": mx(e_est[late, 0]),
            "max_abs_estimate_error_after_1s_y_m": mx(e_est[late, 1]),
            # the tracking error as the controller (and Figs. 11-13) saw it
            "max_abs_estimated_tracking_error_after_1s_x_m": mx(np.abs(d_est[late, 0])),
            "max_abs_estimated_tracking_error_after_1s_y_m": mx(np.abs(d_est[late, 1])),
        })
    if hasattr(plant, "diagnostics"):
        extra.update(plant.diagnostics())
        extra["slip_speed_threshold_m_s"] = float(plant.slip_speed)

    return {**extra, 
        "scenario": sc.name,
        "feedforward_phi": sc.feedforward_phi,
        "position_integral": sc.position_integral,
        "seed": sc.seed,
        "plan_status": getattr(getattr(plan, "status", None), "value", None),
        "plan_samples": len(status),
        "plan_samples_not_ok": int(np.count_nonzero(status != "ok")) if len(status) else 0,
        "warnings": list(warnings or []),
        "max_abs_error_x_m": mx(ex),
        "max_abs_error_y_m": mx(ey),
        "max_abs_error_after_1s_x_m": mx(ex[late]),
        "max_abs_error_after_1s_y_m": mx(ey[late]),
        "settle_time_s": settle,
        "f_cc_initial_n": float(fcc[0]),
        "f_cc_desired_n": float(f_target),
        "f_cc_time_constant_s": tc,
        "max_friction_angle_after_1s_rad": mx(fa[late]),
        "max_friction_angle1_after_1s_rad": mx(fa[late, 0]),
        "max_friction_angle_rad": mx(fa),
        "initial_friction_angles_rad": traj["friction_angle"][0].tolist(),
        "friction_cone_half_angle_rad": float(np.arctan(true.ball.mu)),
        "max_phi_error_after_1s_rad": mx(np.abs(err[late, 3:5])),
        "max_phi1_error_after_1s_rad": mx(np.abs(err[late, 3])),
        "max_phi2_error_after_1s_rad": mx(np.abs(err[late, 4])),
        "min_normal_force_n": float(np.min(traj["normal"])),
        "slip_events": plant.events.count("slip"),
        "separation_events": plant.events.count("separation"),
        "palm_edge_events": plant.events.count("palm_edge"),
        "events": events,
        "run_continues_after_events": "flagged: integration continues with the bilateral rolling model",
        "max_constraint_drift_m": plant.max_drift,
        "max_step_defect_before_projection_m": plant.max_step_defect,
        "max_abs_contact_coordinate_m": float(np.max(np.abs(traj["d"]))),
        "palm_half_length_m": sc.palm_half_length,
        "min_link_clearance_m": float(clear),
        "initial_squeeze_n": float(squeeze),
        "max_abs_torque_n_m": mx(np.abs(traj["tau_applied"])),
        "max_abs_planned_torque_n_m": mx(np.abs(traj["tau_planned"])),
        "max_torque_deviation_from_plan_after_1s_n_m": mx(np.abs(dtau[late])),
        "eq45_max_violation_n": float(np.max(np.abs(check["e_cc"]) - check["bound"])),
        "eq45_holds": bool(np.all(np.abs(check["e_cc"]) <= check["bound"] + 1e-9)),
        "max_decoupling_condition": float(np.nanmax(traj["condition"])) if np.any(
            np.isfinite(traj["condition"])) else float("nan"),
        "model_errors": model_errors,
        "wall_time_s": wall,
        "simulated_time_s": sim_t,
        "realtime_ratio": sim_t / wall if wall > 0 else float("nan")
    }
