"""The plant: two arms and a convex object in closed chain, integrated in full coordinates.

Eqs. (5)-(6) of Paljug, Yun, Kumar 1992 with the rolling constraints of
:mod:`controller.contact` (any :class:`planner.shapes.SupportShape`; a disc by default). At every evaluation the contact forces come out of
the constrained equations (a KKT solve):

    [ M  -A' ] [ q_ddot ]   [ B tau + tau_f - h                   ]
    [ A   0  ] [ lambda ] = [ -A_dot q_dot - 2 a A q_dot - a^2 C  ]

(Baumgarte terms with rate ``a``; zero by default because every step ends with
a projection onto ``C(q) = 0`` and ``A q_dot = 0``, which keeps the drift at
round-off, far below 1e-9 m). Fixed-step RK4 with the torque held (zero-order
hold) over each control period, split into ``substeps``.

Unilateral conditions, Eqs. (15)-(16): after every substep the normal force
``f_i . n_i`` and the friction ratio are checked. A negative normal force is a
*separation* event, a force outside the cone a *slip* event, a contact beyond
the palm's half-length a *palm-edge* event. The integration goes on with the
bilateral rolling model and the run is *flagged*: each event (start time, end
time, contact, worst value) is recorded; after an event the trajectory is no
longer physical, which the metrics say.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from controller.arms import System
from controller.contact import (
    NC,
    NQ,
    NW,
    B_matrix,
    constraints,
    mass_and_bias,
    palm_quantities,
    shape_key,
)
from controller.layout import PARAMS, Layout
from planner import grasp
from planner.shapes import SupportShape

#: Input of the compiled plant functions.
X = Layout(q=NQ, qd=NQ, tau=6, p=PARAMS.size, c=2, alpha=1, w=NW)
#: Output of ``plant_accelerations``.
ACC = Layout(qdd=NQ, lam=NC, n1=2, t1=2, P1=2, d1=1, n2=2, t2=2, P2=2, d2=1, C=NC)
#: Output of ``plant_projection``.
PROJ = Layout(q=NQ, qd=NQ, C=NC)


def _kkt(q, qd, tau_total, p, c, alpha, w, shape=None):
    """Symbolic KKT solve by the Schur complement (M is block diagonal, cheap to invert)."""
    C = constraints(q, p, c, shape)
    A = ca.jacobian(C, q)
    Adqd = ca.jtimes(A @ qd, q, qd)  # A_dot q_dot
    M, h = mass_and_bias(q, qd, p, w)
    Minv = ca.diagcat(ca.inv(M[0:3, 0:3]), ca.inv(M[3:6, 3:6]),
                      ca.diag(1.0 / ca.diag(M[6:9, 6:9])))
    rhs = B_matrix() @ tau_total - h
    S = A @ Minv @ A.T
    # A q_ddot = -A_dot q_dot - 2 a A q_dot - a^2 C  with  q_ddot = Minv (rhs + A' lambda)
    lam = ca.solve(S, -Adqd - 2 * alpha * (A @ qd) - alpha**2 * C - A @ Minv @ rhs)
    qdd = Minv @ (rhs + A.T @ lam)
    return C, A, M, Minv, qdd, lam


def build_full_model(shape: SupportShape | None = None):
    """Compile the plant: x of layout :data:`X` -> :data:`ACC`, :data:`PROJ`, kinetic energy.

    ``shape``: the body's support function (None: the disc of the parameter R).
    """
    x, v = X.symbols()
    q, qd, p, c = v["q"], v["qd"], v["p"], v["c"]
    C, A, M, Minv, qdd, lam = _kkt(q, qd, v["tau"], p, c, v["alpha"], v["w"], shape)
    (n1, t1, P1, d1), (n2, t2, P2, d2) = palm_quantities(q, p, c, shape)
    acc = ca.Function("plant_accelerations", [x], [ACC.stack(
        qdd=qdd, lam=lam, n1=n1, t1=t1, P1=P1, d1=d1, n2=n2, t2=t2, P2=P2, d2=d2, C=C)])
    # projection: one Gauss-Newton step on C(q) = 0, mass-weighted projection of q_dot
    q_new = q - A.T @ ca.solve(A @ A.T, C)
    qd_new = qd - Minv @ A.T @ ca.solve(A @ Minv @ A.T, A @ qd)
    proj = ca.Function("plant_projection", [x], [PROJ.stack(q=q_new, qd=qd_new, C=C)])
    energy = ca.Function("plant_kinetic", [x], [0.5 * ca.dot(qd, M @ qd)])
    return acc, proj, energy


def rk4(acc, q, qd, h: float, k1v):
    """One classical RK4 step of ``q'' = acc(q, q', s)`` with the torque held [m, rad, s].

    ``k1v``: ``acc`` at the start (already evaluated); ``s`` in (0.5, 1.0) is the stage's
    time offset as a fraction of h. Works on numpy arrays and on CasADi SX alike (the
    compiled step of :func:`build_step` is this function on symbols).
    """
    k1q = qd
    k2q, k2v = qd + 0.5 * h * k1v, acc(q + 0.5 * h * k1q, qd + 0.5 * h * k1v, 0.5)
    k3q, k3v = qd + 0.5 * h * k2v, acc(q + 0.5 * h * k2q, qd + 0.5 * h * k2v, 0.5)
    k4q, k4v = qd + h * k3v, acc(q + h * k3q, qd + h * k3v, 1.0)
    return (q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q),
            qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))


def friction_torque(coulomb, qd, eps: float, xp=np):
    """Smoothed Coulomb joint friction ``-F tanh(theta_dot / eps)`` (6,) [N m] (numpy or SX)."""
    return -coulomb * xp.tanh(qd[:6] / eps)


_FULL: dict = {}


def full_model(shape: SupportShape | None = None):
    """The compiled plant functions for a shape (cached; one for every disc)."""
    key = shape_key(shape)
    if key not in _FULL:
        _FULL[key] = build_full_model(key)
    return _FULL[key]


def step_layouts(substeps: int) -> tuple[Layout, Layout]:
    """Input and output layouts of :func:`build_step` for ``substeps`` RK4 substeps.

    In: state q, q_dot; the held torque tau (6,) [N m]; the wrench W [N, N, N m] at the
    start, middle and end of each substep (columns); parameters p, constants c_i [m],
    Baumgarte rate [1/s], Coulomb torques F (6,) [N m] and their tanh width eps [rad/s];
    the substep h [s]. Out: q, q_dot after the step; the :data:`ACC` output at its start;
    per substep the normal and tangential forces [N] and d_i [m] at its start (for
    Eqs. (15)-(16)) and the largest |C(q)| [m] RK4 left before the projection.
    """
    s = int(substeps)
    return (Layout(q=NQ, qd=NQ, tau=6, w=(NW, 3 * s), p=PARAMS.size, c=2, alpha=1,
                   coulomb=6, eps=1, h=1),
            Layout(q=NQ, qd=NQ, acc=ACC.size, normal=(2, s), tangential=(2, s), d=(2, s),
                   defect=s))


def build_step(shape: SupportShape | None = None, substeps: int = 1) -> ca.Function:
    """One control period of :meth:`Plant.advance` as one SX function (layouts of
    :func:`step_layouts`): per substep the KKT accelerations of Eqs. (5)-(6) with the
    smoothed Coulomb friction, :func:`rk4` and one Gauss-Newton projection (the compiled
    ``plant_accelerations`` and ``plant_projection`` called on symbols, so nothing is
    written twice). :meth:`Plant.project` iterates while |C| >= its tolerance; a caller
    of this step redoes the period with :meth:`Plant.advance` when ``defect`` says so.
    """
    IN, OUT = step_layouts(substeps)
    x, v = IN.symbols()
    acc_f, proj_f, _ = full_model(shape)
    q, qd, tau, W, h = v["q"], v["qd"], v["tau"], v["w"], v["h"][0]
    fixed = (v["p"], v["c"], v["alpha"])

    def raw(qs, qds, w):
        tau_total = tau + friction_torque(v["coulomb"], qds, v["eps"][0], ca)
        return acc_f(ca.vertcat(qs, qds, tau_total, *fixed, w))

    first, normal, tangential, d, defect = None, [], [], [], []
    for j in range(int(substeps)):
        out = raw(q, qd, W[:, 3 * j])
        first = out if first is None else first
        lam = out[ACC.slices["lam"]]
        normal.append(lam[[0, 2]])
        tangential.append(lam[[1, 3]])
        d.append(ca.vertcat(out[ACC.slices["d1"]], out[ACC.slices["d2"]]))

        def acc(qs, qds, frac, j=j):
            return raw(qs, qds, W[:, 3 * j + (1 if frac == 0.5 else 2)])[ACC.slices["qdd"]]

        q, qd = rk4(acc, q, qd, h, out[ACC.slices["qdd"]])
        po = proj_f(ca.vertcat(q, qd, ca.DM.zeros(6), *fixed, ca.DM.zeros(NW)))
        defect.append(ca.mmax(ca.fabs(po[PROJ.slices["C"]])))
        q, qd = po[PROJ.slices["q"]], po[PROJ.slices["qd"]]
    return ca.Function("plant_step", [x], [OUT.stack(
        q=q, qd=qd, acc=first, normal=ca.horzcat(*normal), tangential=ca.horzcat(*tangential),
        d=ca.horzcat(*d), defect=ca.vertcat(*defect))], {"cse": True})


_STEP: dict = {}


def step_model(shape: SupportShape | None = None, substeps: int = 1) -> ca.Function:
    """:func:`build_step` for a shape and a substep count (cached)."""
    key = (shape_key(shape), int(substeps))
    if key not in _STEP:
        _STEP[key] = build_step(*key)
    return _STEP[key]


@dataclass
class ContactState:
    """Contact forces and geometry at one instant (world frame)."""

    f1: np.ndarray  # force of palm 1 on the object [N]
    f2: np.ndarray
    normal: np.ndarray  # (2,) f_i . n_i [N], Eq. (15)
    tangential: np.ndarray  # (2,) f_i . t_i [N]
    n1: np.ndarray
    n2: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    d: np.ndarray  # (2,) contact coordinates [m]

    @property
    def e12(self) -> np.ndarray:
        return grasp.e12(self.P1, self.P2)

    @property
    def friction_angle(self) -> np.ndarray:
        """Signed angle of f_i from the normal n_i [rad], (2,) (or (N, 2) for stacks)."""
        return np.stack([grasp.friction_angles(self.f1, self.n1),
                         grasp.friction_angles(self.f2, self.n2)], axis=-1)

    @property
    def f_cc(self) -> float:
        """Critical contact force, Eq. (19) [N] (an (N,) array for stacks)."""
        f = grasp.critical_force(self.f1, self.f2, self.e12)
        return float(f) if np.ndim(f) == 0 else f


@dataclass
class PlantState:
    """The plant's state: time [s], full coordinates q (9,) and their rates q_dot (9,).

    ``contact`` and ``q_ddot`` are filled by :meth:`Plant.step`: the contact forces and
    accelerations at the start of the step just taken.
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    contact: ContactState | None = None
    q_ddot: np.ndarray | None = None


@dataclass
class Event:
    kind: str  # "slip" | "separation" | "palm_edge"
    contact: int  # 1 or 2
    t_start: float
    t_end: float
    worst: float  # slip: max |f_t|/f_n - mu; separation: min f_n [N]; edge: max |d| [m]

    def as_dict(self) -> dict:
        return {"kind": self.kind, "contact": self.contact, "t_start": self.t_start,
                    "t_end": self.t_end, "worst": self.worst}


@dataclass
class EventLog:
    events: list[Event] = field(default_factory=list)
    _open: dict = field(default_factory=dict)

    def update(self, t: float, kind: str, contact: int, active: bool, value: float,
               worse) -> None:
        key = (kind, contact)
        ev = self._open.get(key)
        if active:
            if ev is None:
                ev = Event(kind, contact, t, t, value)
                self._open[key] = ev
                self.events.append(ev)
            ev.t_end = t
            ev.worst = worse(ev.worst, value)
        elif ev is not None:
            del self._open[key]

    def count(self, kind: str) -> int:
        return sum(e.kind == kind for e in self.events)


class Plant:
    """Closed-chain plant with the *true* parameters.

    Parameters
    ----------
    system: true parameters.
    c: rolling constants c_i of Section 2.3 [m].
    coulomb: Coulomb friction torque per joint (6,) [N m], or None; smoothed as
        ``-F tanh(theta_dot / eps)`` with ``eps`` [rad/s].
    baumgarte: Baumgarte rate a [1/s] (0: projection only).
    wrench: external wrench W on the object besides gravity, Eq. (6): (w_fx [N],
        w_fy [N], w_m [N m] about its centre), constant (3,) or a function of t [s].
    """

    def __init__(self, system: System, c: np.ndarray, coulomb: np.ndarray | None = None,
                 eps: float = 0.01, baumgarte: float = 0.0, wrench=None):
        self.system = system
        self.p = system.vector()
        self.c = np.asarray(c, dtype=float)
        self.coulomb = None if coulomb is None else np.asarray(coulomb, dtype=float)
        self.eps = eps
        self.alpha = baumgarte
        from controller._casadi import FastFunction

        self.shape = system.ball.shape  # None: the disc of radius R
        acc, proj, self.kin = full_model(self.shape)
        self.acc, self.proj = FastFunction(acc), FastFunction(proj)
        self.B = np.asarray(B_matrix())
        self.events = EventLog()
        self.max_drift = 0.0  # largest |C(q)| left after projection [m]
        self.max_step_defect = 0.0  # largest |C(q)| an RK4 step leaves before projection [m]
        self.mu = system.ball.mu
        if wrench is None or not callable(wrench):
            w = np.zeros(NW) if wrench is None else np.asarray(wrench, dtype=float)
            self.wrench = lambda t, w=w: w
        else:
            self.wrench = wrench

    # -------------------------------------------------------------- dynamics
    def _x(self, q, qd, tau, t: float = 0.0):
        return X.pack(q=q, qd=qd, tau=tau, p=self.p, c=self.c, alpha=[self.alpha],
                      w=self.wrench(t))

    def friction_torque(self, qd: np.ndarray) -> np.ndarray:
        if self.coulomb is None:
            return np.zeros(6)
        return friction_torque(self.coulomb, qd, self.eps)

    def accelerations(self, q, qd, tau, t: float = 0.0):
        """q_ddot (9,), lambda (4,) and the raw output (:data:`ACC`) of the KKT system above."""
        tau_total = tau + self.friction_torque(qd) if self.coulomb is not None else tau
        out = self.acc(self._x(q, qd, tau_total, t))
        return ACC.get(out, "qdd"), ACC.get(out, "lam"), out

    def contact_state(self, lam: np.ndarray, out: np.ndarray) -> ContactState:
        """The contact forces f_i = lambda_n,i n_i + lambda_t,i t_i (Eq. (4)) and geometry.

        ``lam`` (..., 4) and ``out`` (..., :data:`ACC`) may be stacks of instants (rows);
        the fields are then stacks too.
        """
        g = {k: out[..., ACC.slices[k]] for k in ("n1", "t1", "P1", "d1", "n2", "t2", "P2", "d2")}
        f1 = lam[..., 0, None] * g["n1"] + lam[..., 1, None] * g["t1"]
        f2 = lam[..., 2, None] * g["n2"] + lam[..., 3, None] * g["t2"]
        return ContactState(f1, f2, lam[..., [0, 2]], lam[..., [1, 3]],
                            g["n1"], g["n2"], g["P1"], g["P2"],
                            np.concatenate([g["d1"], g["d2"]], axis=-1))

    def contact(self, q, qd, tau, t: float = 0.0) -> tuple[np.ndarray, ContactState]:
        qdd, lam, out = self.accelerations(q, qd, tau, t)
        return qdd, self.contact_state(lam, out)

    def residual(self, q) -> np.ndarray:
        """C(q) (4,) [m]."""
        return ACC.get(self.acc(self._x(q, np.zeros(9), np.zeros(6))), "C")

    # ------------------------------------------------------------ projection
    def project(self, q, qd, tol: float = 1e-13, max_iter: int = 4):
        """Gauss-Newton onto C(q) = 0, then the mass-weighted projection of q_dot on A q_dot = 0."""
        for it in range(max_iter):
            out = self.proj(self._x(q, qd, np.zeros(6)))
            C = PROJ.get(out, "C")
            if it == 0:
                self.max_step_defect = max(self.max_step_defect, float(np.max(np.abs(C))))
            q, qd = PROJ.get(out, "q"), PROJ.get(out, "qd")
            if np.max(np.abs(C)) < tol:
                break
        C = PROJ.get(out, "C")  # residual before the last (tiny) correction: an upper bound
        self.max_drift = max(self.max_drift, float(np.max(np.abs(C))))
        return q, qd

    # ------------------------------------------------------------- stepping
    def check(self, t: float, cs: ContactState, half_length: float) -> None:
        """Eqs. (15)-(16) and the palm edges; records events."""
        self._check(t, cs.normal, cs.tangential, cs.d, half_length)

    def _check(self, t: float, normal, tangential, d, half_length: float) -> None:
        for i in range(2):
            fn, ft = normal[i], tangential[i]
            self.events.update(t, "separation", i + 1, fn < 0.0, fn, min)  # Eq. (15)
            # |f_t| / f_n; at f_n = 0, Eq. (16) holds only with f_t = 0 (ratio 0)
            ratio = abs(ft) / fn if fn > 0 else (np.inf if ft != 0 else 0.0)
            self.events.update(t, "slip", i + 1, fn >= 0.0 and ratio > self.mu,
                               ratio - self.mu, max)  # Eq. (16)
            self.events.update(t, "palm_edge", i + 1, abs(d[i]) > half_length,
                               abs(d[i]), max)

    def check_many(self, times: np.ndarray, normal: np.ndarray, tangential: np.ndarray,
                   d: np.ndarray, half_length: float) -> None:
        """:meth:`check` at each of the instants ``times`` (K,) [s] in order, from stacked
        normal and tangential forces (K, 2) [N] and contact coordinates (K, 2) [m].

        The same events as K calls of :meth:`check`: only the instants where a condition
        holds, and the one after each (which closes an event), are visited.
        """
        fn, ft = np.asarray(normal, dtype=float), np.asarray(tangential, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(fn > 0, np.abs(ft) / fn, np.where(ft != 0, np.inf, 0.0))
        active = np.any((fn < 0.0) | ((fn >= 0.0) & (ratio > self.mu))
                        | (np.abs(d) > half_length), axis=1)
        visit = active.copy()
        visit[1:] |= active[:-1]
        if self.events._open:  # an event open from before closes at the first instant
            visit[:1] = True
        for k in np.flatnonzero(visit):
            self._check(float(times[k]), fn[k], ft[k], d[k], half_length)

    def step(self, state: PlantState, tau: np.ndarray, dt: float, substeps: int = 1) -> PlantState:
        """Advance ``state`` by dt [s] with the joint torques tau (6,) [N m] held.

        Returns the new state; its ``contact`` and ``q_ddot`` are those at the start of
        the step (what a sensor read at ``state.t`` sees).
        """
        q, qd, qdd, cs = self.advance(state.t, state.q, state.qd, tau, dt, substeps)
        return PlantState(state.t + dt, q, qd, cs, qdd)

    def advance(self, t: float, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt: float,
                substeps: int = 1):
        """Advance by dt with tau held; returns (q, qd, q_ddot at start, contact at start)."""
        h = dt / substeps
        first = None
        half = self.system.palm_half_length
        for k in range(substeps):
            tk = t + k * h
            qdd1, lam, out = self.accelerations(q, qd, tau, tk)
            cs = self.contact_state(lam, out)
            self.check(tk, cs, half)
            if first is None:
                first = (qdd1, cs)

            def acc(qs, qds, frac, tk=tk):
                return self.accelerations(qs, qds, tau, tk + frac * h)[0]

            q, qd = rk4(acc, q, qd, h, qdd1)
            q, qd = self.project(q, qd)
        return q, qd, first[0], first[1]

    def energy(self, q, qd) -> float:
        """Kinetic plus gravitational energy [J] (gravity from the system's vector)."""
        return float(self.kin(self._x(q, qd, np.zeros(6)))) + self.potential(q)

    def potential(self, q) -> float:
        """Gravitational potential of the links and the object [J]."""
        from planner.arms import link_coms

        g = self.system.gravity
        V = -self.system.ball.mass * (g[0] * q[6] + g[1] * q[7])
        for th, arm in ((q[0:3], self.system.arm1), (q[3:6], self.system.arm2)):
            coms, _ = link_coms(np.asarray(th, dtype=float), arm.as_dict())
            for j in range(3):
                V -= arm.masses[j] * (g[0] * float(coms[j][0]) + g[1] * float(coms[j][1]))
        return float(V)

    def constraint_jacobian(self, q) -> np.ndarray:
        """A(q) = dC/dq (4x9), exact (AD)."""
        from controller.contact import constraint_jacobian

        return np.asarray(constraint_jacobian(q, self.p, self.c, self.shape))
