"""MuJoCo as an outside plant, with the interface of :class:`controller.plant.Plant`.

:class:`MujocoPlant` steps the MJCF of :mod:`controller.mjcf` at MuJoCo's own
step (0.25 ms by default) within each control period, with the torque held
(zero-order hold), and reports what the rigid plant reports: the state in the
full coordinates ``q = (theta_1 [3], theta_2 [3], x_O, y_O, phi_O)`` [rad, m]
and their rates, the acceleration and the :class:`~controller.plant.ContactState`
at the start of the period, and the contact events of Eqs. (15)-(16) of
Paljug, Yun, Kumar 1992 -- but all measured from MuJoCo's contacts, with no
rolling constraint imposed:

- *slip*: the tangential velocity of the ball's material point relative to the
  palm's at the contact (MuJoCo's constraint-space contact velocity, along the
  palm's tangent) above ``slip_speed`` [m/s] (soft contacts always creep a
  little; a contact that slips moves at the speed of the motion);
- *separation*: no palm-ball contact and a gap above :data:`SEPARATION_GAP`, or a
  contact whose normal force f_i . n_i is <= 0 (Eq. (15));
- *palm edge*: the measured contact coordinate |d_i| beyond the palm's half-length.

The contact coordinate ``d_i = t_i . (p_i - E_i)`` [m] of each palm is
measured from MuJoCo's contact point ``p_i`` and MuJoCo's palm frame (what a
tactile sensor on the palm reads); :meth:`MujocoPlant.tactile` gives it at the
end of the last step.

A scenario with ``plant = "mujoco"`` runs the closed loop of :mod:`controller.loop`
against this plant (``rolling-contacts simulate --plant mujoco``), by default with
the palms' tactile sensing of :mod:`controller.sensing` every tick.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from controller.arms import System
from controller.mjcf import (
    SLIP_SPEED,
    ContactSettings,
    MjcfError,
    import_mujoco,
    load_model,
    mjcf_from_system,
)
from controller.plant import ContactState, EventLog, PlantState

#: A palm without a MuJoCo contact counts as separated once the gap exceeds this [m]
#: (at t = 0 the planned grasp touches at zero distance, where MuJoCo has no contact yet).
SEPARATION_GAP = 1e-6


def _rolling_residual_function(p: np.ndarray):
    """C(q) of :func:`controller.contact.constraints` compiled for fixed p, with c an input."""
    from controller._casadi import FastFunction
    from controller.contact import constraints

    qs, cs = ca.SX.sym("q", 9), ca.SX.sym("c", 2)
    return FastFunction(ca.Function("rolling_residual", [ca.vertcat(qs, cs)],
                                    [constraints(qs, ca.DM(p), cs)]))


class MujocoPlant:
    """Two Table 1 arms and the ball in MuJoCo, stepped like :class:`controller.plant.Plant`.

    Parameters
    ----------
    system: the true parameters (the MJCF is generated from them).
    c: rolling constants c_i of Section 2.3 [m] at t = 0. MuJoCo does not use
        them; they define the rolling manifold C(q) = 0 against which the drift
        of MuJoCo's contacts (creep, penetration) is measured (``max_drift``).
    coulomb: Coulomb friction torque per joint (6,) [N m], or None; MuJoCo's
        ``frictionloss`` (a true Coulomb constraint, not smoothed).
    eps: accepted for the interface of Plant (its tanh smoothing); MuJoCo's
        friction is not smoothed, so it is not used.
    baumgarte: accepted for the interface of Plant; MuJoCo has no projection.
    settings: MuJoCo step and contact settings (too-soft ones raise MjcfError).
    slip_speed: slip threshold on the contact-point tangential speed [m/s].
    wrench: external wrench W on the ball besides gravity, Eq. (6): (w_fx [N], w_fy [N],
        w_m [N m]), constant (3,) or a function of t [s]; applied as MuJoCo's
        ``xfrc_applied`` on the ball (at its centre), held over each MuJoCo step.
    """

    def __init__(self, system: System, c: np.ndarray, coulomb: np.ndarray | None = None,
                 eps: float = 0.01, baumgarte: float = 0.0,
                 settings: ContactSettings | None = None, slip_speed: float = SLIP_SPEED,
                 wrench=None):
        mujoco = import_mujoco()
        self._mj = mujoco
        self.system = system
        self.p = system.vector()
        self.c = np.asarray(c, dtype=float).reshape(2)
        self.settings = (settings or ContactSettings()).validate()
        self.coulomb = None if coulomb is None else np.asarray(coulomb, float).reshape(6)
        self.xml = mjcf_from_system(system, self.settings, joint_friction=self.coulomb)
        self.model = load_model(self.xml)
        self.data = mujoco.MjData(self.model)
        self.mu = system.ball.mu
        self.slip_speed = float(slip_speed)
        gid = lambda n: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, n)
        sid = lambda n: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, n)
        self._ball = gid("ball")
        self._palms = (gid("palm1"), gid("palm2"))
        self._sites = (sid("palm1_centre"), sid("palm2_centre"))
        self._f6 = np.zeros(6)
        self._C = _rolling_residual_function(self.p)
        self.events = EventLog()
        self.max_drift = 0.0  # largest |C(q)| of the rolling model with the c of t = 0 [m]
        self.max_step_defect = 0.0  # largest change of C(q) over one control period [m]
        self.max_penetration = 0.0  # deepest palm-ball penetration [m]
        self.max_slip_speed = np.zeros(2)  # [m/s] per contact
        self.sliding_distance = np.zeros(2)  # integral of |tangential speed| [m]
        self.max_cone_ratio = np.zeros(2)  # largest |f_t| / f_n [-]
        self._tactile = np.full(2, np.nan)
        self._ball_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "ball")
        if wrench is None or not callable(wrench):
            w = np.zeros(3) if wrench is None else np.asarray(wrench, dtype=float).reshape(3)
            self.wrench = lambda t, w=w: w
        else:
            self.wrench = wrench

    # ------------------------------------------------------------------ state
    def _set_state(self, q, qd, tau, t: float = 0.0) -> None:
        d = self.data
        self._apply_wrench(t)
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise ValueError("MujocoPlant: state q, q_dot must be finite")
        d.qpos[:] = q
        d.qvel[:] = qd
        d.ctrl[:] = np.asarray(tau, float).reshape(6)

    def _apply_wrench(self, t: float) -> None:
        w = self.wrench(t)
        self.data.xfrc_applied[self._ball_body] = (w[0], w[1], 0.0, 0.0, 0.0, w[2])

    def residual(self, q) -> np.ndarray:
        """C(q) (4,) of the rolling model with the contact constants of t = 0 [m]."""
        return self._C(np.r_[np.asarray(q, float), self.c])

    # --------------------------------------------------------------- contacts
    def _palm_frame(self, k: int):
        s = self._sites[k]
        E = self.data.site_xpos[s][:2].copy()
        R = self.data.site_xmat[s].reshape(3, 3)
        return E, R[:2, 0].copy(), R[:2, 1].copy()  # E_i, n_i, t_i

    def _read(self):
        """ContactState and per-contact (slip speed, has contact) from MuJoCo's current data.

        After ``mj_step`` the data hold the contacts and forces of the state the
        step started from; after ``mj_forward``, of the current state.
        """
        mj, m, d = self._mj, self.model, self.data
        f = [np.zeros(2), np.zeros(2)]
        pos_w = [np.zeros(2), np.zeros(2)]
        wsum = np.zeros(2)
        found = np.zeros(2, bool)
        v_t = np.zeros(2)
        depth = 0.0
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = int(con.geom[0]), int(con.geom[1])
            if self._ball not in (g1, g2) or con.exclude or con.efc_address < 0:
                continue
            other = g2 if g1 == self._ball else g1
            if other not in self._palms:
                continue
            k = self._palms.index(other)
            frame = np.asarray(con.frame).reshape(3, 3)  # rows: normal (geom1 -> geom2), t1, t2
            mj.mj_contactForce(m, d, i, self._f6)
            sign = 1.0 if g2 == self._ball else -1.0  # the force acts on geom2
            fw = sign * (frame.T @ self._f6[:3])[:2]
            f[k] += fw
            w = max(float(self._f6[0]), 1e-12)
            pos_w[k] += w * np.asarray(con.pos)[:2]
            wsum[k] += w
            found[k] = True
            adr = int(con.efc_address)
            vel = d.efc_vel[adr + 1] * frame[1] + d.efc_vel[adr + 2] * frame[2]
            E, n, t = self._palm_frame(k)
            v_t[k] = max(v_t[k], abs(float(vel[:2] @ t)))
            depth = max(depth, -float(con.dist))
        r = d.qpos[6:8].copy()
        Rb = self.system.ball.radius
        n_, t_, P_, d_ = [], [], [], []
        for k in range(2):
            E, n, t = self._palm_frame(k)
            p = pos_w[k] / wsum[k] if found[k] else r - Rb * n
            dk = float(t @ (p - E))
            n_.append(n)
            t_.append(t)
            d_.append(dk)
            P_.append(E + dk * t)  # on the palm surface
        cs = ContactState(f[0], f[1], np.array([f[0] @ n_[0], f[1] @ n_[1]]),
                          np.array([f[0] @ t_[0], f[1] @ t_[1]]), n_[0], n_[1], P_[0], P_[1],
                          np.array(d_))
        gap = np.array([n_[k] @ (r - (P_[k])) - Rb for k in range(2)])  # [m], Eq. (15)
        return cs, v_t, found, depth, gap

    def _check(self, t: float, cs: ContactState, v_t, found, depth: float, gap, h: float) -> None:
        half = self.system.palm_half_length
        for i in range(2):
            fn = cs.normal[i] if found[i] else 0.0
            apart = (fn <= 0.0) if found[i] else gap[i] > SEPARATION_GAP
            self.events.update(t, "separation", i + 1, apart, fn, min)
            self.events.update(t, "slip", i + 1, found[i] and v_t[i] > self.slip_speed,
                               float(v_t[i]), max)
            self.events.update(t, "palm_edge", i + 1, abs(cs.d[i]) > half, abs(cs.d[i]), max)
            if found[i]:
                self.max_slip_speed[i] = max(self.max_slip_speed[i], float(v_t[i]))
                self.sliding_distance[i] += float(v_t[i]) * h
                if fn > 0:
                    self.max_cone_ratio[i] = max(self.max_cone_ratio[i],
                                                 abs(cs.tangential[i]) / fn)
        self.max_penetration = max(self.max_penetration, depth)

    def contact(self, q, qd, tau, t: float = 0.0) -> tuple[np.ndarray, ContactState]:
        """q_ddot (9,) and the contact state MuJoCo computes at (q, q_dot, tau) at time t."""
        self._set_state(q, qd, tau, t)
        self._mj.mj_forward(self.model, self.data)
        return self.data.qacc.copy(), self._read()[0]

    # ---------------------------------------------------------------- stepping
    def step(self, state: PlantState, tau: np.ndarray, dt: float, substeps: int = 1) -> PlantState:
        """Advance ``state`` by dt [s] with the joint torques tau (6,) [N m] held.

        As :meth:`controller.plant.Plant.step`: the new state, whose ``contact`` and
        ``q_ddot`` are those at the start of the step.
        """
        q, qd, qdd, cs = self.advance(state.t, state.q, state.qd, tau, dt, substeps)
        return PlantState(state.t + dt, q, qd, cs, qdd)

    def advance(self, t: float, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt: float,
                substeps: int = 1):
        """Advance by dt with tau held; returns (q, qd, q_ddot at start, contact at start).

        MuJoCo's own step sets the number of steps (``dt / timestep``, which must
        be an integer); ``substeps`` is accepted for Plant's interface.
        """
        mj, m, d = self._mj, self.model, self.data
        h = float(m.opt.timestep)
        n = round(dt / h)
        if n < 1 or abs(n * h - dt) > 1e-9 * max(dt, h):
            raise MjcfError(f"control period dt = {dt:g} s is not a multiple of MuJoCo's "
                            f"timestep {h:g} s")
        self._set_state(q, qd, tau, t)
        C0 = self.residual(q)
        d.time = t
        first = None
        for k in range(n):
            self._apply_wrench(t + k * h)
            mj.mj_step(m, d)
            cs, v_t, found, depth, gap = self._read()  # at the state this step started from
            if first is None:
                first = (d.qacc.copy(), cs)
            self._check(t + k * h, cs, v_t, found, depth, gap, h)
        q_new, qd_new = d.qpos.copy(), d.qvel.copy()
        if not (np.all(np.isfinite(q_new)) and np.all(np.isfinite(qd_new))):
            raise MjcfError(f"MuJoCo's state diverged at t = {t:.4f} s")
        C1 = self.residual(q_new)
        self.max_drift = max(self.max_drift, float(np.max(np.abs(C1))))
        self.max_step_defect = max(self.max_step_defect, float(np.max(np.abs(C1 - C0))))
        # the tactile reading at the new state: contacts of the current positions
        mj.mj_kinematics(m, d)
        mj.mj_collision(m, d)
        self._tactile_from_contacts()
        return q_new, qd_new, first[0], first[1]

    def _tactile_from_contacts(self) -> None:
        d = self.data
        acc = np.zeros(2)
        cnt = np.zeros(2)
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = int(con.geom[0]), int(con.geom[1])
            if self._ball not in (g1, g2):
                continue
            other = g2 if g1 == self._ball else g1
            if other not in self._palms:
                continue
            k = self._palms.index(other)
            E, _n, t = self._palm_frame(k)
            acc[k] += float(t @ (np.asarray(con.pos)[:2] - E))
            cnt[k] += 1
        self._tactile = np.where(cnt > 0, acc / np.maximum(cnt, 1), np.nan)

    def tactile(self) -> np.ndarray:
        """Contact coordinates d_i (2,) [m] at the end of the last step (NaN: no contact)."""
        return self._tactile.copy()

    def energy(self, q, qd) -> float:
        """Kinetic plus gravitational energy [J], from MuJoCo (``mj_energyPos/Vel``)."""
        self._set_state(q, qd, np.zeros(6))
        self._mj.mj_forward(self.model, self.data)
        return float(np.sum(self.data.energy))

    def mass_matrix(self, q) -> np.ndarray:
        """MuJoCo's joint-space inertia (9, 9) at q (``mj_fullM``)."""
        self._set_state(q, np.zeros(9), np.zeros(6))
        self._mj.mj_forward(self.model, self.data)
        M = np.zeros((9, 9))
        self._mj.mj_fullM(self.model, self.data, M)
        return M

    def bias(self, q, qd) -> np.ndarray:
        """MuJoCo's bias force (9,): Coriolis, centrifugal and gravity (``qfrc_bias``)."""
        self._set_state(q, qd, np.zeros(6))
        self._mj.mj_forward(self.model, self.data)
        return self.data.qfrc_bias.copy()

    def diagnostics(self) -> dict[str, float]:
        """MuJoCo-specific measures of the run so far (SI units)."""
        return {
            "mujoco_max_penetration_m": float(self.max_penetration),
            "mujoco_max_slip_speed1_m_s": float(self.max_slip_speed[0]),
            "mujoco_max_slip_speed2_m_s": float(self.max_slip_speed[1]),
            "mujoco_sliding_distance1_m": float(self.sliding_distance[0]),
            "mujoco_sliding_distance2_m": float(self.sliding_distance[1]),
            "mujoco_max_cone_ratio1": float(self.max_cone_ratio[0]),
            "mujoco_max_cone_ratio2": float(self.max_cone_ratio[1]),
            "mujoco_timestep_s": float(self.model.opt.timestep),
            "mujoco_time_constant_s": float(self.settings.time_constant),
        }
