"""Closed-loop simulation of Section 5: the paper's simulation (5.1) and experiment (5.2).

A digital controller at a fixed rate (default 1 kHz) against the plant: at each
tick the controller reads the (possibly noisy) state, computes ``u = tau_dot``
(Section 3.2), and the torque it holds over the next period (zero-order hold)
is the integrator state ``tau`` (plus friction compensation and DAC
quantisation in the experiment scenario). The plant integrates the closed
chain in full coordinates with RK4 substeps and records contact events.

Scenarios
---------
``paper`` (Section 5.1): the request of ``examples/paper.json`` (Eq. (35),
T_m = 4 s, y_O = 0.3 m, f_cc^d = 10 N), 8 s, same parameters in plant and
controller. It starts at rest at the planned initial configuration with the
contacts at the palm centres and the torques that hold the arms and the ball
with a squeeze ``initial_squeeze`` [N] below f_cc^d (see
:data:`DEFAULT_PAPER_SQUEEZE` for why it is not half the weight), so that
f_cc rises as the first-order system of Figure 9(a). ``initial_offset`` (3,)
[m, m, rad] displaces the object's start from the plan (default zero).

``experiment`` (Section 5.2): f_cc^d = 12 N and what made the real system
differ: model parameter errors (object mass and link masses, centres of mass
and inertias off by a fraction drawn in [10 %, 20 %] with random sign),
Coulomb joint friction and DAC torque quantisation from Table 1 (compensated
by the controller with its own friction estimate, off by the same kind of
fraction), noisy tactile contact locations (which the object pose is
estimated from) and a noisy force sensor on robot 1 only (the force loop uses
its e12' F_1). Everything random is drawn from ``seed``.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from controller.arms import Ball, System, link_clearance
from controller.control import (
    NonlinearController,
    Reference,
    critical_force,
    f1_e12_desired,
    f1_e12_desired_rate,
)
from controller.plan_source import InProcessPlanSource, plan_arrays
from controller.plant import Plant
from controller.task_space import TaskSpaceModel
from planner.paper import paper_request

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
BRANCHES = (-1, 1)  # elbow branches: links clear the ball (see tests, metrics)

PAPER_REQUEST: dict[str, Any] = paper_request()  # examples/paper.json, Section 5.1

#: Initial squeeze f_cc(0) of the paper scenario, as a fraction of the ball's weight W.
#: The issue suggests W/2. At the plan's initial palm angles (which already lean
#: for the start's x acceleration, 0.49 m/s^2) a static f_cc = W/2 = 2.11 N puts
#: the contact forces 32.7 deg (contact 1) and 30.6 deg (contact 2) off their
#: normals, outside the 26.6 deg cone of mu = 0.5: both contacts slip from
#: t = 0 (measured: slip events of 6 ms and 4 ms). The smallest squeeze that
#: does not slip in the simulated start is 2.62 N = 0.62 W; the default 0.75 W
#: = 3.16 N starts 21.4 deg off the normal, inside the cone with a margin.
DEFAULT_PAPER_SQUEEZE = 0.75


@dataclass
class Scenario:
    """Everything a run needs. Units: SI; fractions are relative errors [-]."""

    name: str = "paper"
    request: dict = field(default_factory=lambda: json.loads(json.dumps(PAPER_REQUEST)))
    duration: float | None = None  # [s]; None: the plan's
    control_rate: float = 1000.0  # [Hz]
    substeps: int = 1  # RK4 steps per control period
    position_integral: bool = False  # not in the paper; see NonlinearController
    torque_hold: str = "midpoint"  # "midpoint" | "state": value held over each period
    feedforward_phi: bool = False
    initial_squeeze: float | None = None  # [N]; None: DEFAULT_PAPER_SQUEEZE x weight
    initial_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    palm_half_length: float = 0.075  # [m]
    # experiment
    model_error: tuple[float, float] = (0.0, 0.0)  # fraction range; (0.1, 0.2) in experiment
    coulomb_friction: bool = False
    friction_compensation: bool = True
    friction_estimate_error: tuple[float, float] = (0.0, 0.0)
    friction_smoothing: float = 0.01  # [rad/s] tanh width of the Coulomb model
    quantize_torque: bool = False
    tactile_noise: float = 0.0  # [m] std of the tactile contact-location noise
    force_noise: float = 0.0  # [N] std of robot 1's force sensor noise
    force_from_sensor: bool = False
    seed: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


def experiment_request() -> dict:
    r = json.loads(json.dumps(PAPER_REQUEST))
    r["critical_force"] = 12.0
    return r


def preset(name: str) -> Scenario:
    """``paper`` or ``experiment`` (module docstring), or a JSON file of Scenario fields.

    A file may name ``"base": "paper" | "experiment"`` and override any field,
    including ``request`` (a planner request).
    """
    if name == "paper":
        req = PAPER_REQUEST
        f = EXAMPLES / "paper.json"
        if f.exists():
            req = json.loads(f.read_text())
        return Scenario(name="paper", request=json.loads(json.dumps(req)))
    if name == "experiment":
        return Scenario(name="experiment", request=experiment_request(), model_error=(0.1, 0.2),
                        coulomb_friction=True, friction_estimate_error=(0.1, 0.2),
                        quantize_torque=True, tactile_noise=1e-3, force_noise=0.2,
                        force_from_sensor=True, substeps=2)
    path = Path(name)
    if not path.exists():
        raise FileNotFoundError(f"no scenario {name!r}: use paper, experiment or a JSON file")
    data = json.loads(path.read_text())
    base = preset(data.pop("base", "paper"))
    data.setdefault("name", path.stem)
    for k in ("initial_offset", "model_error", "friction_estimate_error"):
        if k in data:
            data[k] = tuple(data[k])
    return replace(base, **data)


# ----------------------------------------------------------------------------- set-up


def _signed_fractions(rng: np.random.Generator, lo_hi: tuple[float, float], n: int) -> np.ndarray:
    lo, hi = lo_hi
    return rng.uniform(lo, hi, n) * rng.choice([-1.0, 1.0], n)


def true_system(sc: Scenario) -> System:
    req = sc.request
    obj = req["object"]
    ball = Ball(radius=obj["shape"]["radius"], mass=obj["mass"], inertia=obj.get("inertia"),
                mu=req.get("friction_coefficient", 0.5))
    return System(ball=ball, gravity=tuple(req.get("gravity", (0.0, -9.81))),
                  palm_half_length=sc.palm_half_length)


def estimated_system(true: System, sc: Scenario, rng: np.random.Generator):
    """The controller's parameters: true ones off by signed fractions (Section 5.2)."""
    if sc.model_error == (0.0, 0.0):
        return true, {}
    e = _signed_fractions(rng, sc.model_error, 1 + 2 * 9)
    b = true.ball
    ball = replace(b, mass=b.mass * (1 + e[0]), inertia=b.I * (1 + e[0]))
    a1 = true.arm1.scaled(1 + e[1:4], 1 + e[4:7], 1 + e[7:10])
    a2 = true.arm2.scaled(1 + e[10:13], 1 + e[13:16], 1 + e[16:19])
    errors = dict(object_mass=float(e[0]), arm1_mass=e[1:4].tolist(), arm1_com=e[4:7].tolist(),
                  arm1_inertia=e[7:10].tolist(), arm2_mass=e[10:13].tolist(),
                  arm2_com=e[13:16].tolist(), arm2_inertia=e[16:19].tolist())
    return replace(true, ball=ball, arm1=a1, arm2=a2), errors


def _e12(zeta: np.ndarray, R: float) -> np.ndarray:
    """e12 from the task-space point: P_i = r_O - R n_i, so P_2 - P_1 = R (n_1 - n_2)."""
    n1 = np.array([np.cos(zeta[3]), np.sin(zeta[3])])
    n2 = np.array([np.cos(zeta[4]), np.sin(zeta[4])])
    e = n1 - n2
    return e / np.linalg.norm(e)


class PlanReference:
    """The plan sampled at the control instants, with the set-points of Section 3.2."""

    def __init__(self, arrays: dict[str, np.ndarray]):
        self.a = arrays
        self.t = arrays["t"]
        n = len(self.t)

        a = arrays
        self.zeta = np.column_stack([a["pose"], a["phi1"], a["phi2"]])
        self.zeta_dot = np.column_stack([a["pose_dot"], a["phi1_dot"], a["phi2_dot"]])
        self.zeta_ddot = np.column_stack([a["pose_ddot"], a["phi1_ddot"], a["phi2_ddot"]])
        # the plan stops at the second derivative of phi: its third by differencing
        phddd = [np.gradient(a[k], self.t) for k in ("phi1_ddot", "phi2_ddot")]
        self.zeta_dddot = np.column_stack([a["pose_dddot"], *phddd])
        self.f_cc_d = a["f_cc_desired"]
        self.f_cc_d_dot = np.gradient(self.f_cc_d, self.t) if n > 1 else np.zeros(n)
        # planned e12 and its rate, for the rate of the force set-point of Eq. (38)
        n1 = np.column_stack([np.cos(a["phi1"]), np.sin(a["phi1"])])
        n2 = np.column_stack([np.cos(a["phi2"]), np.sin(a["phi2"])])
        d = n1 - n2  # e12 of a circle is along n_1 - n_2 (P_i = r_O - R n_i)
        d_dot = (a["phi1_dot"][:, None] * np.column_stack([-n1[:, 1], n1[:, 0]])
                 - a["phi2_dot"][:, None] * np.column_stack([-n2[:, 1], n2[:, 0]]))
        dn = np.linalg.norm(d, axis=1)[:, None]
        self.e12 = d / dn
        self.e12_dot = (d_dot - np.einsum("ij,ij->i", self.e12, d_dot)[:, None] * self.e12) / dn

    def index(self, t: float) -> int:
        return int(min(max(np.searchsorted(self.t, t - 1e-9), 0), len(self.t) - 1))

    def at(self, t: float) -> int:
        return self.index(t)


@dataclass
class Result:
    scenario: Scenario
    traj: dict[str, np.ndarray]
    metrics: dict[str, Any]
    plan: dict[str, np.ndarray]


def run(sc: Scenario, plan_source=None, progress: bool = True) -> Result:
    """Simulate one scenario; returns the trajectory and the metrics."""
    wall0 = time.perf_counter()
    rng = np.random.default_rng(sc.seed)
    source = plan_source or InProcessPlanSource()
    plan = plan_arrays(source.get_plan(sc.request))
    ref = PlanReference(plan)
    true = true_system(sc)
    est, model_errors = estimated_system(true, sc, rng)
    R = true.ball.radius
    g = np.asarray(true.gravity)

    # initial configuration: planned, contacts at the palm centres (d_i = 0)
    zeta0 = ref.zeta[0].copy()
    zeta0[:3] += np.asarray(sc.initial_offset)
    c = -R * (zeta0[2] - zeta0[3:5])  # d_i = R (phi_O - phi_i) + c_i = 0
    plant_model = TaskSpaceModel(true, c, BRANCHES)
    T0 = plant_model.terms(zeta0, np.zeros(5))
    coulomb = None
    if sc.coulomb_friction:
        coulomb = np.r_[true.arm1.friction_torque, true.arm2.friction_torque]
    plant = Plant(true, c, coulomb=coulomb, eps=sc.friction_smoothing)
    q, qd = T0.q, T0.q_dot

    model = TaskSpaceModel(est, c, BRANCHES)
    ctrl = NonlinearController(model, feedforward_phi=sc.feedforward_phi,
                               position_integral=sc.position_integral)
    weight = true.ball.mass * float(np.linalg.norm(g))
    squeeze = sc.initial_squeeze if sc.initial_squeeze is not None else DEFAULT_PAPER_SQUEEZE * weight
    y2_0 = f1_e12_desired(squeeze, est.ball.mass, np.zeros(2), g, T0.e12)
    tau = ctrl.holding_torque(zeta0, y2_0)

    comp_est = None
    if coulomb is not None and sc.friction_compensation:
        comp_est = coulomb * (1 + _signed_fractions(rng, sc.friction_estimate_error, 6))
    res = np.r_[true.arm1.torque_resolution, true.arm2.torque_resolution]

    dt = 1.0 / sc.control_rate
    duration = sc.duration if sc.duration is not None else float(ref.t[-1])
    n = int(round(duration / dt))
    rec = {k: [] for k in ("t", "q", "qd", "qdd", "tau", "tau_applied", "f1", "f2", "normal",
                           "tangential", "friction_angle", "d", "e12", "f_cc", "y2", "y2_d",
                           "y2_meas", "zeta", "zeta_meas", "zeta_d", "condition")}
    it = range(n)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=f"simulate {sc.name}", unit="step", mininterval=0.5, leave=False)
    cs_last = None
    for k in it:
        t = k * dt
        zeta = np.r_[q[6:9], q[0:3].sum(), q[3:6].sum()]
        zeta_dot = np.r_[qd[6:9], qd[0:3].sum(), qd[3:6].sum()]
        zeta_m = zeta.copy()
        if sc.tactile_noise > 0:  # object pose from both palms' tactile d_i, averaged
            dd = rng.normal(0.0, sc.tactile_noise, 2)
            t1 = np.array([-np.sin(zeta[3]), np.cos(zeta[3])])
            t2 = np.array([-np.sin(zeta[4]), np.cos(zeta[4])])
            zeta_m[0:2] += 0.5 * (dd[0] * t1 + dd[1] * t2)
            zeta_m[2] += 0.5 * (dd[0] + dd[1]) / R
        i = ref.at(t)
        # force set-point, Eq. (38), on the controller's e12 estimate and mass estimate
        e12_m = _e12(zeta_m, R)
        y2_d = f1_e12_desired(ref.f_cc_d[i], est.ball.mass, ref.zeta_ddot[i, :2], g, e12_m)
        y2_d_dot = f1_e12_desired_rate(ref.f_cc_d_dot[i], est.ball.mass, ref.zeta_ddot[i, :2],
                                       ref.zeta_dddot[i, :2], g, ref.e12[i],
                                       # e12 turns with the planned palm rates: fed forward
                                       # only with them (off reproduces the paper's loop)
                                       ref.e12_dot[i] if sc.feedforward_phi else 0.0 * g)
        r = Reference(ref.zeta[i], ref.zeta_dot[i], ref.zeta_ddot[i], ref.zeta_dddot[i], y2_d,
                      y2_d_dot)
        y2_meas = None
        if sc.force_from_sensor:  # robot 1's wrist sensor, latest sample (one period old)
            if cs_last is None:
                cs_last = plant.contact(q, qd, tau)[1]
            F1m = cs_last.f1 + rng.normal(0.0, sc.force_noise, 2)
            y2_meas = float(e12_m @ F1m)
        out = ctrl(zeta_m, zeta_dot, tau, r, y2_measured=y2_meas, t=t, dt=dt)
        # the torque held over [t, t + dt]: the integrator state, or (midpoint hold) its
        # average over the period, tau + u dt / 2, which removes the half-period lag a plain
        # hold of the integrator adds (the x error after 1 s drops from ~0.1 mm to ~microns)
        applied = tau + 0.5 * dt * out.u if sc.torque_hold == "midpoint" else tau.copy()
        if comp_est is not None:
            applied += comp_est * np.tanh(qd[:6] / sc.friction_smoothing)
        if sc.quantize_torque:
            applied = np.round(applied / res) * res
        q_new, qd_new, qdd, cs = plant.step(t, q, qd, applied, dt, sc.substeps)
        cs_last = cs
        e12 = cs.e12
        rec["t"].append(t)
        rec["q"].append(q)
        rec["qd"].append(qd)
        rec["qdd"].append(qdd)
        rec["tau"].append(tau.copy())
        rec["tau_applied"].append(applied)
        rec["f1"].append(cs.f1)
        rec["f2"].append(cs.f2)
        rec["normal"].append(cs.normal)
        rec["tangential"].append(cs.tangential)
        rec["friction_angle"].append(cs.friction_angle)
        rec["d"].append(cs.d)
        rec["e12"].append(e12)
        rec["f_cc"].append(critical_force(cs.f1, cs.f2, e12))
        rec["y2"].append(float(e12 @ cs.f1))
        rec["y2_d"].append(y2_d)
        rec["y2_meas"].append(out.y2)
        rec["zeta"].append(zeta)
        rec["zeta_meas"].append(zeta_m)
        rec["zeta_d"].append(ref.zeta[i])
        rec["condition"].append(out.condition)
        q, qd = q_new, qd_new
        tau = tau + dt * out.u  # Eq. (21): the torque integrator, held over the next period
    traj = {k: np.asarray(v) for k, v in rec.items()}
    idx = np.array([ref.at(t) for t in traj["t"]])
    traj["zeta_d_ddot"] = ref.zeta_ddot[idx]
    traj["f_cc_d"] = ref.f_cc_d[idx]
    wall = time.perf_counter() - wall0
    metrics = compute_metrics(traj, plant, true, est, sc, wall, squeeze, model_errors)
    return Result(sc, traj, metrics, plan)


# ---------------------------------------------------------------------------- metrics


def eq45_check(traj, true: System, est: System) -> dict[str, np.ndarray]:
    """Appendix A: |e_cc| <= |e_1| + m_O |e_r| |e12| + |e_w| + |dm_O| |r_t^d''| |e12|, Eq. (45)."""
    g = np.asarray(true.gravity)
    m, md = true.ball.mass, est.ball.mass
    e12 = traj["e12"]
    rdd = traj["qdd"][:, 6:8]
    rdd_d = traj["zeta_d_ddot"][:, :2]
    f1 = traj["f1"]
    f1d = np.array([f1_e12_desired(fc, md, a, g, e) for fc, a, e in
                    zip(traj["f_cc_d"], rdd_d, e12)])  # Eq. (38)
    e_cc = traj["f_cc_d"] - traj["f_cc"]  # Eq. (39)
    e_1 = f1d - np.einsum("ij,ij->i", f1, e12)  # Eq. (40)
    e_r = rdd_d - rdd  # Eq. (41)
    e_w = (md - m) * (e12 @ g)  # Eq. (42), w_f = m g
    bound = (np.abs(e_1) + m * np.linalg.norm(e_r, axis=1) + np.abs(e_w)
             + abs(md - m) * np.linalg.norm(rdd_d, axis=1))  # Eq. (45)
    return dict(e_cc=e_cc, bound=bound)


def compute_metrics(traj, plant: Plant, true: System, est: System, sc: Scenario, wall: float,
                    squeeze: float, model_errors: dict) -> dict[str, Any]:
    t = traj["t"]
    err = traj["zeta"] - traj["zeta_d"]
    err[:, 2:] = (err[:, 2:] + np.pi) % (2 * np.pi) - np.pi
    late = t >= 1.0
    ex, ey = np.abs(err[:, 0]), np.abs(err[:, 1])
    big = np.nonzero((ex >= 1e-4) | (ey >= 1e-4))[0]
    settle = 0.0 if len(big) == 0 else float(t[min(big[-1] + 1, len(t) - 1)])
    if len(big) and big[-1] == len(t) - 1:
        settle = float("nan")
    fcc = traj["f_cc"]
    f0, f_target = fcc[0], traj["f_cc_d"][0]
    reached = np.nonzero((fcc - f0) >= 0.632 * (f_target - f0))[0] if f_target != f0 else []
    tc = float(t[reached[0]]) if len(reached) else float("nan")
    fa = np.abs(traj["friction_angle"])
    check = eq45_check(traj, true, est)
    # clearance of links 1-2 to the ball, every 10 ms
    clear = np.inf
    for k in range(0, len(t), 10):
        q = traj["q"][k]
        for j, arm in enumerate((true.arm1, true.arm2)):
            clear = min(clear, link_clearance(q[3 * j:3 * j + 3], arm, q[6:8], true.ball.radius))
    events = [e.as_dict() for e in plant.events.events]
    sim_t = float(len(t) / sc.control_rate)
    mx = lambda a: float(np.max(a)) if len(a) else float("nan")
    return dict(
        scenario=sc.name,
        feedforward_phi=sc.feedforward_phi,
        position_integral=sc.position_integral,
        seed=sc.seed,
        max_abs_error_x_m=mx(ex),
        max_abs_error_y_m=mx(ey),
        max_abs_error_after_1s_x_m=mx(ex[late]),
        max_abs_error_after_1s_y_m=mx(ey[late]),
        settle_time_s=settle,
        f_cc_initial_n=float(f0),
        f_cc_desired_n=float(f_target),
        f_cc_time_constant_s=tc,
        max_friction_angle_after_1s_rad=mx(fa[late]),
        max_friction_angle1_after_1s_rad=mx(fa[late, 0]),
        max_friction_angle_rad=mx(fa),
        initial_friction_angles_rad=traj["friction_angle"][0].tolist(),
        friction_cone_half_angle_rad=float(np.arctan(true.ball.mu)),
        max_phi_error_after_1s_rad=mx(np.abs(err[late, 3:5])),
        max_phi1_error_after_1s_rad=mx(np.abs(err[late, 3])),
        max_phi2_error_after_1s_rad=mx(np.abs(err[late, 4])),
        min_normal_force_n=float(np.min(traj["normal"])),
        slip_events=plant.events.count("slip"),
        separation_events=plant.events.count("separation"),
        palm_edge_events=plant.events.count("palm_edge"),
        events=events,
        run_continues_after_events="flagged: integration continues with the bilateral rolling model",
        max_constraint_drift_m=plant.max_drift,
        max_step_defect_before_projection_m=plant.max_step_defect,
        max_abs_contact_coordinate_m=float(np.max(np.abs(traj["d"]))),
        palm_half_length_m=sc.palm_half_length,
        min_link_clearance_m=float(clear),
        initial_squeeze_n=float(squeeze),
        eq45_max_violation_n=float(np.max(np.abs(check["e_cc"]) - check["bound"])),
        eq45_holds=bool(np.all(np.abs(check["e_cc"]) <= check["bound"] + 1e-9)),
        max_decoupling_condition=float(np.max(traj["condition"])),
        model_errors=model_errors,
        wall_time_s=wall,
        simulated_time_s=sim_t,
        realtime_ratio=sim_t / wall if wall > 0 else float("nan"),
    )


# ----------------------------------------------------------------------------- output


def _json_safe(value):
    """Metrics as strict JSON: a non-finite number (e.g. ``settle_time_s`` of a run whose
    errors never stay below 0.1 mm, or a time constant never reached) becomes null."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    return value


def write_outputs(result: Result, outdir: Path) -> list[Path]:
    """metrics.json, trajectory.npz + trajectory.csv, and the figures; returns the paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    m = outdir / "metrics.json"
    m.write_text(json.dumps(_json_safe(result.metrics), indent=2, allow_nan=False) + "\n")
    paths.append(m)
    npz = outdir / "trajectory.npz"
    np.savez_compressed(npz, **result.traj)
    paths.append(npz)
    csv = outdir / "trajectory.csv"
    cols, names = [], []
    for k, v in result.traj.items():
        v2 = v.reshape(len(v), -1)
        cols.append(v2)
        names += [k] if v2.shape[1] == 1 else [f"{k}_{j}" for j in range(v2.shape[1])]
    np.savetxt(csv, np.hstack(cols), delimiter=",", header=",".join(names), comments="",
               fmt="%.9g")
    paths.append(csv)
    from controller.figures import plot_all

    paths += plot_all(result, outdir)
    return paths
