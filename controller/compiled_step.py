"""The closed loop of :mod:`controller.loop` with one compiled control step and one compiled
plant step per tick, evaluated into reused buffers.

The generic loop (:func:`controller.loop.run` with ``fast=False``) calls Python objects
every tick: the controller of Section 3.2 (:class:`controller.loop.PaperController`), the
plant's RK4 (:meth:`controller.plant.Plant.advance`), per-step dataclasses and an SVD
condition number. Here the same parts are compiled, not rewritten:

* the control step: :meth:`TaskSpaceModel`'s ``control_terms`` (Eqs. (22)-(25)), the
  set-point of Eq. (38) (:func:`planner.grasp.f1_e12_setpoint` called on symbols), the law
  of Eqs. (24)-(25), (27) (:meth:`NonlinearController.law` over CasADi) and the torque
  integrator of Eq. (21) (:meth:`PaperController.torques`);
* the plant step: :func:`controller.plant.build_step` (the KKT accelerations of Eqs.
  (5)-(6), :func:`controller.plant.rk4` and the projection).

What depends only on the plan is computed ahead over the whole time grid with the same
numpy functions (the reference's e12 and its rate from
:meth:`TaskSpaceModel.contact_direction`, f_r of Eq. (29) and the rate of Eq. (38)); the
log goes into preallocated arrays and the logged columns (forces, friction angles, f_cc,
the condition number of Phi) are computed from them after the run, by the functions the
generic loop calls per tick. Per tick the step only checks a bound on the condition
number (``cond_2 <= |Phi|_F |Phi^-1|_F``): the exact value is taken, and
:class:`DecouplingError` raised, only when the bound passes the controller's limit.

Sensors with noise, backlash or tactile readings, and the actuators' friction
compensation and quantisation, stay the Python objects of the generic loop between the
two compiled steps, drawing from the generator in the same order.

Both steps run on CasADi's virtual machine, or as C compiled once per machine
(:func:`jit`, cached under :func:`cache_dir` by a hash of the generated source) when a C
compiler is found: ``ROLLING_CONTACTS_JIT`` = ``0`` (never), ``1`` (always) or ``auto``
(default: when the cache has it or the run has at least :data:`JIT_MIN_TICKS` ticks).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from controller.control import CASADI, NonlinearController, Reference
from controller.errors import DecouplingError
from controller.layout import PARAMS, Layout
from controller.plant import ACC, Plant, step_layouts, step_model
from controller.task_space import CONTROL, compiled
from planner import grasp

#: Runs with at least this many ticks compile the steps to C under ``auto`` (the paper: 8001).
JIT_MIN_TICKS = 4000
#: Input of the control step: plant state, torque state, the integral of the position
#: error, the measured pose (used when ``use_zeta_m``), robot 1's e12'F_1 reading (used
#: when ``use_y2_meas``), the model's c_i, one row of the reference, the model's
#: parameters, the gains (k0, k1, k2, ki, kf) and the period [s].
CIN = Layout(q=9, qd=9, tau=6, integral=5, zeta_m=5, use_zeta_m=1, y2_meas=1, use_y2_meas=1,
             c=2, zeta_d=5, zeta_d_dot=5, zeta_d_ddot=5, zeta_d_dddot=5, f_cc_d=1, f_r=2,
             y2_d_dot=1, w=3, w_dot=3, p=PARAMS.size, gains=5, dt=1)
#: Output of the control step: the torque held over the period [N m], the next torque
#: state and integral, the true and measured task-space points, y2_d of Eq. (38), the y2
#: of the force loop, Phi of Eq. (25) and the Frobenius bound on its condition number.
COUT = Layout(applied=6, tau=6, integral=5, zeta=5, zeta_meas=5, y2_d=1, y2=1, Phi=(6, 6),
              cond_bound=1)
#: The reference columns of :data:`CIN`, contiguous.
REF_KEYS = ("zeta_d", "zeta_d_dot", "zeta_d_ddot", "zeta_d_dddot", "f_cc_d", "f_r",
            "y2_d_dot", "w", "w_dot")


def build_control(ctrl: NonlinearController, paper) -> ca.Function:
    """The control step of :class:`controller.loop.PaperController` (layouts :data:`CIN`,
    :data:`COUT`) for its model's branches and shape and its options."""
    x, v = CIN.symbols()
    q, qd = v["q"], v["qd"]
    zeta = ca.vertcat(q[6:9], q[0] + q[1] + q[2], q[3] + q[4] + q[5])
    zeta_dot = ca.vertcat(qd[6:9], qd[0] + qd[1] + qd[2], qd[3] + qd[4] + qd[5])
    zeta_m = ca.if_else(v["use_zeta_m"] > 0.5, v["zeta_m"], zeta)
    _, control = compiled(ctrl.model.branches, ctrl.model.shape)
    o = CONTROL.split(control(ca.vertcat(zeta_m, zeta_dot, v["tau"], v["p"], v["c"], v["w"],
                                         v["w_dot"])))
    e12 = np.array([o["e12"][0], o["e12"][1]], dtype=object)
    f_r = np.array([v["f_r"][0], v["f_r"][1]], dtype=object)
    with warnings.catch_warnings():  # numpy's abs on an SX scalar is CasADi's fabs
        warnings.simplefilter("ignore", FutureWarning)
        y2_d = grasp.f1_e12_setpoint(v["f_cc_d"][0], f_r, e12)  # Eq. (38)
    y2 = ca.if_else(v["use_y2_meas"] > 0.5, v["y2_meas"][0], o["y2"][0])
    ref = Reference(v["zeta_d"], v["zeta_d_dot"], v["zeta_d_ddot"], v["zeta_d_dddot"], y2_d,
                    v["y2_d_dot"][0])
    gains = [v["gains"][i] for i in range(5)]
    Phi = o["Phi"]
    u, integral = ctrl.law(Phi, o["L"], o["z3"], zeta_m, zeta_dot, ref, y2, v["integral"],
                           v["dt"][0], xp=CASADI, gains=gains)
    applied, tau_next = paper.torques(v["tau"], u, v["dt"][0])
    bound = ca.norm_fro(Phi) * ca.norm_fro(ca.solve(Phi, ca.DM.eye(6)))
    return ca.Function("control_step", [x], [COUT.stack(
        applied=applied, tau=tau_next, integral=integral, zeta=zeta, zeta_meas=zeta_m,
        y2_d=y2_d, y2=y2, Phi=Phi, cond_bound=bound)], {"cse": True})


_CONTROL: dict = {}


def control_model(ctrl: NonlinearController, paper) -> ca.Function:
    """:func:`build_control`, cached by what it compiles in."""
    key = (ctrl.model.branches, ctrl.model.shape, bool(ctrl.feedforward_phi), bool(ctrl.ki),
           paper.torque_hold)
    from controller.contact import shape_key

    key = key[:1] + (shape_key(key[1]),) + key[2:]
    if key not in _CONTROL:
        _CONTROL[key] = build_control(ctrl, paper)
    return _CONTROL[key]


# ---------------------------------------------------------------------- evaluation


def cache_dir() -> Path:
    """Where compiled steps are kept: ``ROLLING_CONTACTS_CACHE`` or the user's cache."""
    env = os.environ.get("ROLLING_CONTACTS_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "rolling-contacts" / "casadi"


def compiler() -> str | None:
    """The C compiler CasADi's generated code is built with (``CC``, cc or gcc), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


FLAGS = ("-O1", "-shared", "-fPIC")


def _source(f: ca.Function) -> str:
    cg = ca.CodeGenerator(f.name())
    cg.add(f)
    return cg.dump()


_DIGEST: dict[int, tuple[ca.Function, str]] = {}


def cached(f: ca.Function) -> Path:
    """The cache file of a function's compiled C (present or not): its name and a hash of
    the generated source, the flags and CasADi's version (a changed formula is a new file)."""
    if id(f) not in _DIGEST:  # f is kept alive with its digest, so the id stays its own
        text = _source(f) + " ".join(FLAGS) + ca.__version__
        _DIGEST[id(f)] = (f, hashlib.sha256(text.encode()).hexdigest()[:20])
    return cache_dir() / f"{f.name()}-{_DIGEST[id(f)][1]}.so"


def jit(f: ca.Function) -> ca.Function:
    """``f`` as compiled C (built on first use and cached on disk); raises OSError if the
    compiler is missing or fails."""
    path = cached(f)
    if not path.exists():
        cc = compiler()
        if cc is None:
            raise OSError("no C compiler (cc, gcc or $CC) found")
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
            src, lib = Path(tmp) / f"{f.name()}.c", Path(tmp) / "lib.so"
            src.write_text(_source(f))
            done = subprocess.run([cc, *FLAGS, str(src), "-o", str(lib)], capture_output=True,
                                  text=True, check=False)
            if done.returncode:
                raise OSError(f"{cc} failed on {f.name()}: {done.stderr[-500:]}")
            os.replace(lib, path)  # atomic: concurrent runs see a whole file or none
    return ca.external(f.name(), str(path))


class Evaluator:
    """A one-vector function evaluated in place: write ``x``, call, read ``r``."""

    def __init__(self, f: ca.Function):
        self.f = f
        self.x = np.zeros(f.nnz_in(0))
        self.r = np.zeros(f.nnz_out(0))
        self._buf, self._eval = f.buffer()
        self._buf.set_arg(0, memoryview(self.x))
        self._buf.set_res(0, memoryview(self.r))

    def __call__(self) -> np.ndarray:
        self._eval()
        return self.r


def jit_wanted(ticks: int, funcs) -> bool:
    """Whether ``auto`` (or ``ROLLING_CONTACTS_JIT``) compiles the steps of this run."""
    mode = os.environ.get("ROLLING_CONTACTS_JIT", "auto").strip().lower()
    if mode in ("0", "false", "no", "off"):
        return False
    if mode in ("1", "true", "yes", "on"):
        return True
    if compiler() is None:
        return False
    return ticks >= JIT_MIN_TICKS or all(cached(f).exists() for f in funcs)


def evaluators(funcs, ticks: int, warn: list[str]):
    """Evaluators of ``funcs``, as compiled C when :func:`jit_wanted`, else CasADi's VM."""
    if jit_wanted(ticks, funcs):
        try:
            return [Evaluator(jit(f)) for f in funcs], True
        except (OSError, RuntimeError) as exc:  # no compiler, no cache, a bad library
            warn.append(f"compiled step unavailable, CasADi's virtual machine used: {exc}")
    return [Evaluator(f) for f in funcs], False


# ---------------------------------------------------------------------------- loop


def supports(s, controller) -> bool:
    """Whether the setup ``s`` of :func:`controller.loop.setup` runs here: the default
    controller (a :class:`controller.loop.PaperController` that ``setup`` built, when no
    controller was given) on the rigid plant."""
    return controller is None and type(s.plant) is Plant


def reference_rows(s, paper) -> np.ndarray:
    """The reference columns of :data:`CIN` at every tick (K, ...), computed ahead."""
    ref, est, ctrl = s.ref, paper.est, paper.ctrl
    g = np.asarray(est.gravity)
    m = est.ball.mass
    f_r = grasp.resultant_force(m, ref.zeta_ddot[:, :2], g, ref.wrench[:, :2])  # Eq. (29)
    f_r_dot = grasp.resultant_force(m, ref.zeta_dddot[:, :2], 0 * g, ref.wrench_dot[:, :2])
    e12_d, e12_d_dot = ctrl.model.contact_direction(ref.zeta, ref.zeta_dot)
    y2_d_dot = grasp.f1_e12_setpoint_rate(
        ref.f_cc_d_dot, f_r, f_r_dot, e12_d, e12_d_dot if paper.feedforward_phi else 0 * g)
    return np.column_stack([ref.zeta, ref.zeta_dot, ref.zeta_ddot, ref.zeta_dddot,
                            ref.f_cc_d, f_r, y2_d_dot, ref.wrench, ref.wrench_dot])


def wrench_samples(s, t_state: np.ndarray, h: float, substeps: int) -> np.ndarray:
    """The plant's W at the start, middle and end of every substep (K, 9 substeps)."""
    w = s.ref.wrench
    K = len(t_state)
    if np.all(w == w[:1]):
        return np.tile(w[0], (K, 3 * substeps))
    j = np.arange(substeps)
    tk = t_state[:, None] + j[None, :] * h  # as Plant.advance: t + k h
    at = np.stack([tk, tk + 0.5 * h, tk + 1.0 * h], axis=-1).reshape(K, -1)
    out = np.stack([np.interp(at, s.ref.t, w[:, i]) for i in range(3)], axis=-1)
    return out.reshape(K, -1)  # per substep: (w(t), w(t + h/2), w(t + h)), 3 each


def run_loop(s, sc, progress: bool = True) -> tuple[dict[str, np.ndarray], list[str]]:
    """The ticks of :func:`controller.loop.run` for a setup :func:`supports` accepts.

    Returns the log (the columns of :data:`controller.loop.LOG_KEYS`, and
    ``zeta_estimated`` with tactile sensing) and warnings. The plant's events and drift
    figures are updated as the generic loop does.
    """
    plant, paper = s.plant, s.controller
    ctrl: NonlinearController = paper.ctrl
    dt = 1.0 / sc.control_rate
    S = int(sc.substeps)
    h = dt / S
    K = len(s.times)
    last = K - 1
    SIN, SOUT = step_layouts(S)
    warn: list[str] = []
    (cf, pf), _ = evaluators([control_model(ctrl, paper), step_model(plant.shape, S)],
                                      K, warn)
    xc, rc, xp, rp = cf.x, cf.r, pf.x, pf.r

    # what stays fixed over the run
    sensors, tactile, act = s.sensors, s.tactile, s.actuators
    ideal = tactile is None and sensors.tactile_noise == 0 and sensors.backlash == 0.0
    use_force = bool(sensors.force_from_sensor)
    plain_act = act.compensation is None and act.resolution is None
    xc[CIN.slices["p"]] = ctrl.model.p
    xc[CIN.slices["c"]] = ctrl.model.c
    xc[CIN.slices["gains"]] = ctrl.gains()
    xc[CIN.slices["dt"]] = dt
    xc[CIN.slices["use_zeta_m"]] = 0.0 if ideal else 1.0
    xc[CIN.slices["use_y2_meas"]] = 1.0 if use_force else 0.0
    xc[CIN.slices["integral"]] = ctrl.integral
    xc[CIN.slices["tau"]] = paper.tau
    xp[SIN.slices["p"]] = plant.p
    xp[SIN.slices["c"]] = plant.c
    xp[SIN.slices["alpha"]] = plant.alpha
    xp[SIN.slices["coulomb"]] = 0.0 if plant.coulomb is None else plant.coulomb
    xp[SIN.slices["eps"]] = plant.eps
    xp[SIN.slices["h"]] = h
    state = s.state
    xc[0:18] = xp[0:18] = np.r_[state.q, state.qd]
    t_state = np.empty(K)  # the plant's clock: t0 + dt + dt + ... as PlantState.t
    t = float(state.t)
    for k in range(K):
        t_state[k] = t
        t += dt
    R = reference_rows(s, paper)
    Wp = wrench_samples(s, t_state, h, S)

    ref_sl = slice(CIN.slices["zeta_d"].start, CIN.slices["w_dot"].stop)
    tau_sl = slice(CIN.slices["tau"].start, CIN.slices["integral"].stop)
    ctau_sl = slice(COUT.slices["tau"].start, COUT.slices["integral"].stop)
    app_sl, w_sl, stau_sl = COUT.slices["applied"], SIN.slices["w"], SIN.slices["tau"]
    i_bound = COUT.slices["cond_bound"].start
    def_sl = SOUT.slices["defect"]
    zm_sl, y2m_sl, cm_sl = CIN.slices["zeta_m"], CIN.slices["y2_meas"], CIN.slices["c"]
    max_cond, tol = ctrl.max_condition, 1e-13
    half = plant.system.palm_half_length

    CL = np.empty((K, COUT.size))
    PL = np.empty((K, SOUT.size))
    applied_log = np.empty((K, 6))
    estimates: list[np.ndarray] = []
    fallback = np.zeros(K, dtype=bool)  # periods redone by Plant.advance
    checked = 0  # events replayed up to this period
    tau_cmd = paper.tau.copy()
    tau0 = paper.tau.copy()
    f1_last = None
    if use_force:
        f1_last = plant.contact(state.q, state.qd, tau_cmd, float(s.times[0]))[1].f1
    steps = range(K)
    if progress:
        from tqdm import tqdm

        steps = tqdm(steps, desc=f"simulate {sc.name}", unit="step", mininterval=0.5,
                     leave=False)
    for k in steps:
        xc[ref_sl] = R[k]
        if not ideal:
            q = xc[0:9].copy()
            theta_m = sensors.encoders(q[:6], tau_cmd)
            if tactile is not None:
                est = tactile(q, theta_m)
                zeta_m = est.zeta
                xc[cm_sl] = est.c
                estimates.append(est.zeta)
            else:
                zeta_m = sensors.pose(np.r_[q[6:9], q[0:3].sum(), q[3:6].sum()])
                zeta_m[3:5] = theta_m[0:3].sum(), theta_m[3:6].sum()
            xc[zm_sl] = zeta_m
            if use_force:
                xc[y2m_sl] = sensors.force(f1_last, zeta_m)
        cf()
        if not rc[i_bound] <= max_cond:  # the bound passed: the exact figure decides
            cond = float(np.linalg.cond(COUT.get(rc, "Phi")))
            if not np.isfinite(cond) or cond > max_cond:
                raise DecouplingError(cond, max_cond, float(s.times[k]))
        if plain_act:
            xp[stau_sl] = rc[app_sl]
        else:  # friction compensation, DAC counts
            xp[stau_sl] = act(rc[app_sl], xp[9:18])
        if not ideal:  # the command the encoders' backlash sides with next tick
            tau_cmd = rc[app_sl].copy()
        applied_log[k] = xp[stau_sl]
        xc[tau_sl] = rc[ctau_sl]
        xp[w_sl] = Wp[k]
        pf()
        PL[k] = rp
        CL[k] = rc
        if k < last:
            if rp[def_sl].max() >= tol:  # Plant.project would iterate: redo the period
                plant.check_many(*_events(t_state, PL, checked, k, S, h, SOUT, half))
                q_new, qd_new, _, _ = plant.advance(t_state[k], xp[0:9].copy(),
                                                    xp[9:18].copy(), applied_log[k], dt, S)
                fallback[k], checked = True, k + 1
                rp[0:9], rp[9:18] = q_new, qd_new
                PL[k, 0:18] = rp[0:18]
            xc[0:18] = rp[0:18]
            xp[0:18] = rp[0:18]
        if use_force:
            lam = rp[SOUT.slices["acc"]][ACC.slices["lam"]]
            f1_last = plant.contact_state(lam, rp[SOUT.slices["acc"]]).f1
    plant.check_many(*_events(t_state, PL, checked, last, S, h, SOUT, half))
    stepped = np.arange(K) < last
    own = stepped & ~fallback
    if np.any(own):
        worst = float(np.max(PL[own][:, def_sl]))
        plant.max_step_defect = max(plant.max_step_defect, worst)
        plant.max_drift = max(plant.max_drift, worst)
    paper.tau = CL[-1, COUT.slices["tau"]].copy()
    ctrl.integral = CL[-1, COUT.slices["integral"]].copy()
    traj = _log(s, plant, CL, PL, applied_log, SOUT, tau0)
    if estimates:
        traj["zeta_estimated"] = np.asarray(estimates)
    return traj, warn


def _events(t_state, PL, start: int, stop: int, S: int, h: float, SOUT: Layout, half: float):
    """The per-substep instants and forces of periods [start, stop) for Plant.check_many."""
    rows = PL[start:stop]
    n = len(rows)
    tk = (t_state[start:stop, None] + np.arange(S)[None, :] * h).reshape(-1)

    def block(name):  # (2, S) column-major per row -> (n S, 2), substeps in order
        return rows[:, SOUT.slices[name]].reshape(n * S, 2)

    return tk, block("normal"), block("tangential"), block("d"), half


def _log(s, plant: Plant, CL, PL, applied, SOUT: Layout, tau0) -> dict[str, np.ndarray]:
    """The generic loop's columns from the stacked step outputs (the same functions)."""
    K = len(CL)
    acc = PL[:, SOUT.slices["acc"]]
    cs = plant.contact_state(acc[:, ACC.slices["lam"]], acc)
    q = np.vstack([s.state.q, PL[:-1, 0:9]])
    qd = np.vstack([s.state.qd, PL[:-1, 9:18]])
    tau = np.vstack([tau0, CL[:-1, COUT.slices["tau"]]])
    e12 = cs.e12
    Phi = CL[:, COUT.slices["Phi"]].reshape(K, 6, 6).transpose(0, 2, 1)  # column-major
    return {
        "t": np.asarray(s.times, dtype=float), "q": q, "qd": qd,
        "qdd": acc[:, ACC.slices["qdd"]].copy(), "tau": tau, "tau_applied": applied,
        "f1": cs.f1, "f2": cs.f2, "normal": cs.normal, "tangential": cs.tangential,
        "friction_angle": cs.friction_angle, "d": cs.d, "e12": e12,
        "f_cc": grasp.critical_force(cs.f1, cs.f2, e12),  # Eq. (19)
        "y2": np.einsum("ij,ij->i", e12, cs.f1),
        "y2_d": CL[:, COUT.slices["y2_d"]][:, 0].copy(),
        "y2_meas": CL[:, COUT.slices["y2"]][:, 0].copy(),
        "zeta": CL[:, COUT.slices["zeta"]].copy(),
        "zeta_meas": CL[:, COUT.slices["zeta_meas"]].copy(),
        "zeta_d": s.ref.zeta, "condition": np.linalg.cond(Phi),
        "wrench": wrench_samples(s, np.asarray(s.times, dtype=float), 0.0, 1)[:, 0:3],
    }
