"""The closed loop of Section 5: a digital controller at a fixed rate against the plant.

At each tick k (t = k / control_rate) the controller reads the (possibly noisy)
state, computes the torque to hold over the next period, the actuators turn it
into joint torques, and the plant integrates the closed chain in full
coordinates (RK4 substeps) with the external wrench of the plan acting on the
object, recording contact events. The last tick (t = duration) is logged
without a step, so the log spans the whole plan.

The controller is any callable ``controller(obs: Observation) -> tau`` (6,)
[N m]; the default is :class:`PaperController`, the feedback of Section 3.2
with the torque integrator of Eq. (21). The default controller on the rigid plant
runs the same ticks through two compiled steps (:mod:`controller.compiled_step`);
``run(..., fast=False)`` keeps the loop below for it too.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from controller.actuators import Actuators
from controller.arms import System
from controller.contact import rolling_constants
from controller.control import NonlinearController, Reference
from controller.errors import PlanRefused
from controller.plan_source import InProcessPlanSource, plan_arrays
from controller.plant import Plant, PlantState
from controller.reference import ReferenceTable, reference_table
from controller.scenario import DEFAULT_PAPER_SQUEEZE, Scenario
from controller.sensing import TactileSensing, table1_sensors
from controller.sensors import Sensors
from controller.task_space import TaskSpaceModel
from planner import grasp

#: Sample statuses a simulation refuses: the plan has no forces there, or the arms
#: cannot realise it.
REFUSED = ("infeasible", "solver_failed", "unreachable", "collision", "joint_limit",
           "torque_limit")


@dataclass
class Observation:
    """What a controller sees at one tick.

    t [s]; zeta, zeta_dot: measured task-space point (x_O, y_O, phi_O, phi_1, phi_2) and
    its rate; y2_measured: robot 1's e12' F_1 [N] or None; tau: the torque last
    commanded [N m]; ref: the reference at t (:class:`ReferenceSample`); dt: period [s];
    state: the plant's true state (for controllers that cheat on purpose);
    contact_constants: the c_i (2,) [m] consistent with this tick's tactile readings
    (Section 2.3, :class:`controller.sensing.TactileSensing`), or None without them.
    """

    t: float
    zeta: np.ndarray
    zeta_dot: np.ndarray
    y2_measured: float | None
    tau: np.ndarray
    ref: ReferenceSample
    dt: float
    state: PlantState
    contact_constants: np.ndarray | None = None


@dataclass
class ReferenceSample:
    """One row of the reference (:class:`controller.reference.ReferenceTable`)."""

    zeta: np.ndarray
    zeta_dot: np.ndarray
    zeta_ddot: np.ndarray
    zeta_dddot: np.ndarray
    f_cc_d: float
    f_cc_d_dot: float
    wrench: np.ndarray
    wrench_dot: np.ndarray
    tau1: np.ndarray
    tau2: np.ndarray


def _row(tab: ReferenceTable, k: int) -> ReferenceSample:
    return ReferenceSample(tab.zeta[k], tab.zeta_dot[k], tab.zeta_ddot[k], tab.zeta_dddot[k],
                           float(tab.f_cc_d[k]), float(tab.f_cc_d_dot[k]), tab.wrench[k],
                           tab.wrench_dot[k], tab.tau1[k], tab.tau2[k])


class PaperController:
    """Section 3.2 with the torque integrator of Eq. (21) and the set-point of Eq. (38).

    Parameters
    ----------
    ctrl: the feedback law on the controller's model.
    est: the parameters the controller believes (mass for Eq. (38)).
    tau0: initial torque state [N m].
    torque_hold: "midpoint" holds tau + u dt / 2 over the period (the average of the
        integrator over it, which removes the half-period lag of a plain hold), "state"
        holds tau.
    feedforward_phi: feed the rate of e12 (from the planned phi rates) into y2_d's rate.
    """

    def __init__(self, ctrl: NonlinearController, est: System, tau0: np.ndarray,
                 torque_hold: str = "midpoint", feedforward_phi: bool = False):
        self.ctrl = ctrl
        self.est = est
        self.tau = np.asarray(tau0, dtype=float).copy()
        self.torque_hold = torque_hold
        self.feedforward_phi = feedforward_phi
        self.log: dict[str, float] = {}

    def __call__(self, obs: Observation) -> np.ndarray:
        ref, est = obs.ref, self.est
        g = np.asarray(est.gravity)
        m = est.ball.mass
        # the controller's model knows the wrench of Eq. (6) the plan assumes
        self.ctrl.model.wrench = ref.wrench
        self.ctrl.model.wrench_dot = ref.wrench_dot
        if obs.contact_constants is not None:  # the model's contacts follow the palms' readings
            self.ctrl.model.c = np.asarray(obs.contact_constants, dtype=float)
        e12_m, _ = self.ctrl.model.contact_direction(obs.zeta)  # any convex shape
        e12_d, e12_d_dot = self.ctrl.model.contact_direction(ref.zeta, ref.zeta_dot)
        f_r = grasp.resultant_force(m, ref.zeta_ddot[:2], g, ref.wrench[:2])  # model's mass
        f_r_dot = grasp.resultant_force(m, ref.zeta_dddot[:2], 0 * g, ref.wrench_dot[:2])
        y2_d = float(grasp.f1_e12_setpoint(ref.f_cc_d, f_r, e12_m))  # Eq. (38)
        # e12 turns with the planned palm rates: fed forward only with them (off
        # reproduces the paper's loop)
        y2_d_dot = float(grasp.f1_e12_setpoint_rate(
            ref.f_cc_d_dot, f_r, f_r_dot, e12_d, e12_d_dot if self.feedforward_phi else 0 * g))
        r = Reference(ref.zeta, ref.zeta_dot, ref.zeta_ddot, ref.zeta_dddot, y2_d, y2_d_dot)
        out = self.ctrl(obs.zeta, obs.zeta_dot, self.tau, r, y2_measured=obs.y2_measured,
                        t=obs.t, dt=obs.dt)
        applied, tau_next = self.torques(self.tau, out.u, obs.dt)
        self.log = {"y2_d": y2_d, "y2_meas": out.y2, "condition": out.condition}
        self.tau = tau_next
        return applied

    def torques(self, tau, u, dt: float):
        """(torque held over the period, next torque state) [N m] from u = tau_dot [N m/s].

        Eq. (21), tau' = u, integrated over the period dt [s]; numpy or CasADi SX.
        """
        applied = tau + 0.5 * dt * u if self.torque_hold == "midpoint" else \
            (tau.copy() if isinstance(tau, np.ndarray) else tau)
        return applied, tau + dt * u  # Eq. (21): the torque integrator


def refuse(plan) -> None:
    """Raise :class:`PlanRefused` (one line) if the plan has samples a run cannot follow."""
    status = np.asarray(getattr(plan, "sample_status", []))
    bad = np.flatnonzero(np.isin(status, REFUSED))
    if not len(bad):
        return
    kinds = ", ".join(sorted(set(status[bad].tolist())))
    why = plan.diagnosis.message if getattr(plan, "diagnosis", None) is not None else \
        f"first at t = {float(plan.t[bad[0]]):.4g} s"
    raise PlanRefused("plan", f"status {plan.status.value}: {len(bad)} samples cannot be "
                      f"simulated ({kinds}); {why}")


def _signed_fractions(rng: np.random.Generator, lo_hi, n: int) -> np.ndarray:
    lo, hi = lo_hi
    return rng.uniform(lo, hi, n) * rng.choice([-1.0, 1.0], n)


def true_system(sc: Scenario) -> System:
    """The plant's parameters, from the scenario's validated plan request."""
    return System.from_request(sc.plan_request, palm_half_length=sc.palm_half_length)


def estimated_system(true: System, sc: Scenario, rng: np.random.Generator):
    """The controller's parameters: true ones off by signed fractions (Section 5.2)."""
    if tuple(sc.model_error) == (0.0, 0.0):
        return true, {}
    e = _signed_fractions(rng, sc.model_error, 1 + 2 * 9)
    b = true.ball
    ball = replace(b, mass=b.mass * (1 + e[0]), inertia=b.I * (1 + e[0]))
    a1 = true.arm1.scaled(1 + e[1:4], 1 + e[4:7], 1 + e[7:10])
    a2 = true.arm2.scaled(1 + e[10:13], 1 + e[13:16], 1 + e[16:19])
    errors = {"object_mass": float(e[0]), "arm1_mass": e[1:4].tolist(), "arm1_com": e[4:7].tolist(),
                  "arm1_inertia": e[7:10].tolist(), "arm2_mass": e[10:13].tolist(),
                  "arm2_com": e[13:16].tolist(), "arm2_inertia": e[16:19].tolist()}
    return replace(true, ball=ball, arm1=a1, arm2=a2), errors


@dataclass
class Result:
    """A run: the scenario, the log (``traj``), the metrics and the plan's arrays."""

    scenario: Scenario
    traj: dict[str, np.ndarray]
    metrics: dict[str, Any]
    plan: dict[str, np.ndarray]
    warnings: list[str] = field(default_factory=list)
    plant: Plant | None = None


@dataclass
class Setup:
    """Everything built before the first tick."""

    plan: Any
    arrays: dict
    ref: ReferenceTable
    true: System
    est: System
    model_errors: dict
    plant: Plant
    state: PlantState
    controller: Callable
    sensors: Sensors
    actuators: Actuators
    squeeze: float
    times: np.ndarray
    tactile: TactileSensing | None = None


def setup(sc: Scenario, plan_source=None, controller=None) -> Setup:
    """Plan, refuse what cannot be run, build plant, controller, sensors and actuators."""
    rng = np.random.default_rng(sc.seed)
    source = plan_source or InProcessPlanSource()
    plan = source.get_plan(sc.request)
    refuse(plan)
    arrays = plan_arrays(plan)
    dt = 1.0 / sc.control_rate
    duration = sc.duration if sc.duration is not None else float(arrays["t"][-1] - arrays["t"][0])
    n = round(duration / dt)
    times = arrays["t"][0] + dt * np.arange(n + 1)
    ref = reference_table(arrays, times)
    true = true_system(sc)
    est, model_errors = estimated_system(true, sc, rng)
    R = true.ball.radius
    g = np.asarray(true.gravity)

    # initial configuration: planned, contacts at the palm centres (d_i = 0)
    zeta0 = ref.zeta[0].copy()
    zeta0[:3] += np.asarray(sc.initial_offset)
    c = rolling_constants(true.ball.support, zeta0)  # d_i = 0 (disc: c_i = -R (phi_O - phi_i))
    branches = true.elbows
    plant_model = TaskSpaceModel(true, c, branches)
    plant_model.wrench = ref.wrench[0]
    on_plan = sc.start == "on_plan"
    zeta_dot0 = ref.zeta_dot[0] if on_plan else np.zeros(5)
    zeta_ddot0 = ref.zeta_ddot[0] if on_plan else np.zeros(5)
    T0 = plant_model.terms(zeta0, zeta_dot0)
    coulomb = None
    if sc.coulomb_friction:
        coulomb = np.r_[true.arm1.friction_torque, true.arm2.friction_torque]
    wrench_at = _wrench_function(ref)
    plant = make_plant(sc, true, c, coulomb, wrench_at)
    state = PlantState(float(times[0]), T0.q, T0.q_dot)

    weight = true.ball.mass * float(np.linalg.norm(g))
    squeeze = sc.initial_squeeze if sc.initial_squeeze is not None else \
        DEFAULT_PAPER_SQUEEZE * weight
    model = TaskSpaceModel(est, c, branches)
    model.wrench = ref.wrench[0]
    ctrl = NonlinearController(model, position_pole=sc.position_pole, force_pole=sc.force_pole,
                               feedforward_phi=sc.feedforward_phi,
                               position_integral=sc.position_integral)
    if controller is None:
        e12_0, _ = model.contact_direction(zeta0)
        f_r0 = grasp.resultant_force(est.ball.mass, zeta_ddot0[:2], g, ref.wrench[0, :2])
        y2_0 = float(grasp.f1_e12_setpoint(squeeze, f_r0, e12_0))  # Eq. (38)
        tau0 = ctrl.holding_torque(zeta0, y2_0, zeta_dot0, zeta_ddot0)
        controller = PaperController(ctrl, est, tau0, sc.torque_hold, sc.feedforward_phi)
    comp = None
    if coulomb is not None and sc.friction_compensation:
        comp = coulomb * (1 + _signed_fractions(rng, sc.friction_estimate_error, 6))
    res = np.r_[true.arm1.torque_resolution, true.arm2.torque_resolution] \
        if sc.quantize_torque else None
    tactile = None
    if sc.tactile != "off":
        sensors = table1_sensors(noise=sc.tactile_noise) if sc.tactile == "table1" else None
        tactile = TactileSensing((true.arm1, true.arm2), (est.arm1, est.arm2), est.ball.radius,
                                 c, sensors, sc.tactile_noise, rng)
    pose_noise = sc.tactile_noise if tactile is None else 0.0  # else: in the readings
    return Setup(plan, arrays, ref, true, est, model_errors, plant, state, controller,
                 Sensors(rng, R, pose_noise, sc.force_noise, sc.force_from_sensor, sc.backlash),
                 Actuators(comp, sc.friction_smoothing, res), squeeze, times, tactile)


def make_plant(sc: Scenario, true: System, c: np.ndarray, coulomb: np.ndarray | None, wrench):
    """The scenario's plant: :class:`controller.plant.Plant` (rigid rolling, Eqs. (5)-(6)) or
    :class:`controller.mujoco_plant.MujocoPlant` (``plant = "mujoco"``, its settings)."""
    if sc.plant == "mujoco":
        from controller.mujoco_plant import MujocoPlant

        return MujocoPlant(true, c, coulomb=coulomb, eps=sc.friction_smoothing,
                           settings=sc.mujoco.settings(), slip_speed=sc.mujoco.slip_speed,
                           wrench=wrench)
    return Plant(true, c, coulomb=coulomb, eps=sc.friction_smoothing, wrench=wrench)


def _wrench_function(ref: ReferenceTable):
    """W(t) for the plant: constant, or linear between the control instants."""
    w = ref.wrench
    if np.all(w == w[:1]):
        w0 = w[0].copy()
        return lambda t: w0
    t = ref.t

    def at(s: float) -> np.ndarray:
        return np.array([np.interp(s, t, w[:, j]) for j in range(3)])

    return at


LOG_KEYS = ("t", "q", "qd", "qdd", "tau", "tau_applied", "f1", "f2", "normal", "tangential",
            "friction_angle", "d", "e12", "f_cc", "y2", "y2_d", "y2_meas", "zeta", "zeta_meas",
            "zeta_d", "condition", "wrench")


def run(sc: Scenario, plan_source=None, progress: bool = True, controller=None,
        fast: bool = True) -> Result:
    """Simulate one scenario; returns the log, the metrics and the plan.

    ``fast``: run the default controller on the rigid plant through the compiled steps of
    :mod:`controller.compiled_step` (the same log to round-off); False, or a custom
    controller, or the MuJoCo plant: the generic loop below, one Python call per part
    per tick.

    Raises :class:`controller.errors.PlanRefused` for a plan with samples a run cannot
    follow, and the scenario's own errors for bad fields.
    """
    wall0 = time.perf_counter()
    s = setup(sc, plan_source, controller)
    if fast:
        from controller import compiled_step

        if compiled_step.supports(s, controller):
            traj, notes = compiled_step.run_loop(s, sc, progress)
            return _finish(sc, s, traj, wall0, notes)
    plant, state, ctrl = s.plant, s.state, s.controller
    dt = 1.0 / sc.control_rate
    rec: dict[str, list] = {k: [] for k in LOG_KEYS}
    estimates: list[np.ndarray] = []
    steps = range(len(s.times))
    if progress:
        from tqdm import tqdm

        steps = tqdm(steps, desc=f"simulate {sc.name}", unit="step", mininterval=0.5,
                     leave=False)
    cs_last = None
    tau_cmd = getattr(ctrl, "tau", np.zeros(6))
    last = len(s.times) - 1
    for k in steps:
        t = float(s.times[k])
        q, qd = state.q, state.qd
        zeta = np.r_[q[6:9], q[0:3].sum(), q[3:6].sum()]
        zeta_dot = np.r_[qd[6:9], qd[0:3].sum(), qd[3:6].sum()]
        c_obs = None
        theta_m = s.sensors.encoders(q[:6], tau_cmd)  # motor-side encoders (backlash)
        if s.tactile is not None:  # Section 5.2: the pose from encoders and tactile contacts
            est = s.tactile(q, theta_m)
            zeta_m, c_obs = est.zeta, est.c
            estimates.append(est.zeta)
        else:
            zeta_m = s.sensors.pose(zeta)
            zeta_m[3:5] = theta_m[0:3].sum(), theta_m[3:6].sum()
        if cs_last is None:
            cs_last = plant.contact(q, qd, tau_cmd, t)[1]
        y2_meas = s.sensors.force(cs_last.f1, zeta_m)
        ref = _row(s.ref, k)
        obs = Observation(t, zeta_m, zeta_dot, y2_meas, tau_cmd, ref, dt, state, c_obs)
        tau_state = np.array(getattr(ctrl, "tau", tau_cmd), dtype=float)  # before the update
        tau_cmd = np.asarray(ctrl(obs), dtype=float)
        applied = s.actuators(tau_cmd, qd)
        if k < last:
            state = plant.step(state, applied, dt, sc.substeps)
            qdd, cs = state.q_ddot, state.contact
        else:  # the final instant: logged, not stepped
            qdd, cs = plant.contact(q, qd, applied, t)
        cs_last = cs
        log = getattr(ctrl, "log", {})
        e12 = cs.e12
        rec["t"].append(t)
        rec["q"].append(q)
        rec["qd"].append(qd)
        rec["qdd"].append(qdd)
        rec["tau"].append(tau_state)
        rec["tau_applied"].append(applied)
        rec["f1"].append(cs.f1)
        rec["f2"].append(cs.f2)
        rec["normal"].append(cs.normal)
        rec["tangential"].append(cs.tangential)
        rec["friction_angle"].append(cs.friction_angle)
        rec["d"].append(cs.d)
        rec["e12"].append(e12)
        rec["f_cc"].append(cs.f_cc)
        rec["y2"].append(float(e12 @ cs.f1))
        rec["y2_d"].append(log.get("y2_d", np.nan))
        rec["y2_meas"].append(log.get("y2_meas", np.nan))
        rec["zeta"].append(zeta)
        rec["zeta_meas"].append(zeta_m)
        rec["zeta_d"].append(ref.zeta)
        rec["condition"].append(log.get("condition", np.nan))
        rec["wrench"].append(plant.wrench(t))
    traj = {k: np.asarray(v) for k, v in rec.items()}
    if estimates:
        traj["zeta_estimated"] = np.asarray(estimates)
    return _finish(sc, s, traj, wall0, [])


def _finish(sc: Scenario, s: Setup, traj: dict, wall0: float, notes: list[str]) -> Result:
    """The plan's columns added to the log, the metrics, the result."""
    from controller.metrics import compute_metrics

    traj["zeta_d_ddot"] = s.ref.zeta_ddot
    traj["f_cc_d"] = s.ref.f_cc_d
    traj["tau_planned"] = np.column_stack([s.ref.tau1, s.ref.tau2])
    wall = time.perf_counter() - wall0
    warnings = list(getattr(s.plan, "warnings", []) or []) + list(notes)
    metrics = compute_metrics(traj, s.plant, s.true, s.est, sc, wall, s.squeeze,
                              s.model_errors, plan=s.plan, warnings=warnings)
    return Result(sc, traj, metrics, s.arrays, warnings, s.plant)
