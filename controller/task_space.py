"""The controller's model: task-space dynamics, Eqs. (7)-(14) of Paljug, Yun, Kumar 1992.

``zeta = (x_O, y_O, phi_O, phi_1, phi_2)`` [m, m, rad, rad, rad] (Section 2.3):

    zeta_ddot = f(zeta, zeta_dot) + g(zeta) tau          Eq. (7)
    F_1       = a(zeta, zeta_dot) + b(zeta) tau          Eqs. (8), (12)

How it is built. With rolling the system is holonomic of mobility 5, so the
full coordinates are an explicit function ``q = q(zeta)``: the palm centre is
``E_i = r_O - h(psi_i) n_i - (c_i - int_pi^psi_i h) t_i`` (the rolling constraints of
:mod:`controller.contact` solved for E_i, ``psi_i = phi_i - phi_O + pi``; for a disc
``E_i = r_O - R n_i - d_i t_i`` with ``d_i = R (phi_O - phi_i) + c_i``, Section 2.3)
and the joint angles follow from the analytic inverse kinematics on the chosen
elbow branch. Then ``q_dot = J zeta_dot``, ``q_ddot = J zeta_ddot + J_dot zeta_dot``
and projecting Eqs. (5)-(6) onto the constraint manifold (``J' A' = 0``)
eliminates the contact forces:

    U = J' M J                       (task-space inertia, the U of Eq. (11))
    f = -U^-1 J' (h + M J_dot zeta_dot),   g = U^-1 J' B

This is the elimination of Eqs. (9)-(11) done in one step; it needs no inverse
of the arm Jacobians J_i, so it holds at arm singularities too. The contact
forces follow from Eq. (5)-(6) once ``q_ddot`` is known,
``lambda = (A A')^-1 A (M q_ddot + h - B tau)``, which is Eqs. (12)-(13).

The model takes its own parameter vector (:meth:`System.vector`), so the plant
can run with the true parameters and the controller with its estimates.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from controller.arms import System, inverse_kinematics, unpack
from controller.contact import (
    NW,
    B_matrix,
    constraint_jacobian,
    mass_and_bias,
    object_shape,
    palm_quantities,
    rolling_terms,
    shape_key,
)
from controller.layout import PARAMS, Layout
from planner import grasp

#: Input of the compiled model functions: task-space state, torques, parameters, rolling
#: constants c_i and the external wrench W of Eq. (6).
X = Layout(zeta=5, zeta_dot=5, tau=6, p=PARAMS.size, c=2, w=NW, w_dot=NW)
#: Output of ``task_space``: Eq. (7) f, g; Eqs. (8), (12) a, b (F_1) and a2, b2 (F_2); e12;
#: the full coordinates and their rates; the IK cosines (reach).
TERMS = Layout(f=5, g=(5, 6), a=2, b=(2, 6), a2=2, b2=(2, 6), e12=2, q=9, qd=9, cos2=2)
#: Output of ``control_terms``: Phi of Eq. (25), the Lie derivatives L, the model's
#: zeta_ddot, y2 = e12' F_1 (Eq. (23)), F_1, F_2 and e12.
CONTROL = Layout(Phi=(6, 6), L=6, z3=5, y2=1, F1=2, F2=2, e12=2)


def q_of_zeta(zeta, p, c, branches, shape=None):
    """Full coordinates q (9,) of a task-space point, and the IK cosines (for reach checks).

    ``shape``: the body's support function (None: the disc of the parameter R).
    """
    a1, a2, obj = unpack(p)
    body = object_shape(shape, obj)
    r = zeta[0:2]
    ths, cos2 = [], []
    for k, arm in enumerate((a1, a2)):
        phi = zeta[3 + k]
        n = ca.vertcat(ca.cos(phi), ca.sin(phi))
        t = ca.vertcat(-ca.sin(phi), ca.cos(phi))
        h, _dh, rolled = rolling_terms(body, phi - zeta[2])
        E = r - h * n - (c[k] - rolled) * t  # C_n,i = C_t,i = 0 solved for E_i
        th, c2 = inverse_kinematics(E, phi, arm, branches[k])
        ths.append(th)
        cos2.append(c2)
    return ca.vertcat(ths[0], ths[1], zeta[0:3]), ca.vertcat(*cos2)


def build_task_space(branches: tuple[int, int], shape=None):
    """Compile the task-space model and the Lie derivatives the controller needs."""
    x, v = X.symbols()
    zeta, zd, tau, p, c, w = v["zeta"], v["zeta_dot"], v["tau"], v["p"], v["c"], v["w"]
    q, cos2 = q_of_zeta(zeta, p, c, branches, shape)
    J = ca.jacobian(q, zeta)
    qd = J @ zd
    Jdzd = ca.jtimes(qd, zeta, zd)  # J_dot zeta_dot
    M, h = mass_and_bias(q, qd, p, w)  # Eqs. (5)-(6) with the external wrench W
    B = B_matrix()
    U = J.T @ M @ J  # Eq. (11)
    fg = ca.solve(U, ca.horzcat(J.T @ (h + M @ Jdzd), J.T @ B))  # one factorisation of U
    f, g = -fg[:, 0], fg[:, 1:]  # Eq. (7)
    zdd = f + g @ tau
    qdd = J @ zdd + Jdzd
    A = constraint_jacobian(q, p, c, shape)
    lam = ca.solve(A @ A.T, A @ (M @ qdd + h - B @ tau))  # Eqs. (12)-(13)
    (n1, t1, P1, _), (n2, t2, P2, _) = palm_quantities(q, p, c, shape)
    F1 = lam[0] * n1 + lam[1] * t1
    F2 = lam[2] * n2 + lam[3] * t2
    a = ca.substitute(F1, tau, ca.DM.zeros(6))
    b = ca.jacobian(F1, tau)
    a2 = ca.substitute(F2, tau, ca.DM.zeros(6))
    b2 = ca.jacobian(F2, tau)
    e = P2 - P1
    e12 = e / ca.norm_2(e)

    model = ca.Function("task_space", [x], [TERMS.stack(
        f=f, g=g, a=a, b=b, a2=a2, b2=b2, e12=e12, q=q, qd=qd, cos2=cos2)])

    # Section 3.2: state x = (zeta, zeta_dot, tau), xi = (zeta_dot, f + g tau, 0), eta = (0, 0, I).
    x12 = ca.vertcat(zeta, zd)
    xi12 = ca.vertcat(zd, zdd)
    y2 = ca.dot(e12, F1)  # Eq. (23)
    # L_xi^3 y1 and L_xi y2 (the tau part of xi is zero); a time-varying wrench W(t) adds
    # its own rate, (d zeta''/d W) W' and (d y2/d W) W', fed forward from the plan
    # (one forward sweep along (xi, W') gives both: L = [L_xi^3 y1; L_xi y2])
    L = ca.jtimes(ca.vertcat(zdd, y2), ca.vertcat(x12, w), ca.vertcat(xi12, v["w_dot"]))
    Phi = ca.vertcat(g, ca.jacobian(y2, tau))  # decoupling matrix, Eq. (25)
    control = ca.Function("control_terms", [x], [CONTROL.stack(
        Phi=Phi, L=L, z3=zdd, y2=y2, F1=F1, F2=F2, e12=e12)], {"cse": True})
    return model, control


_CACHE: dict = {}


def compiled(branches: tuple[int, int], shape=None):
    """The compiled model for elbow branches and a shape (cached; one for every disc)."""
    key = (tuple(int(b) for b in branches), shape_key(shape))
    if key not in _CACHE:
        _CACHE[key] = build_task_space(*key)
    return _CACHE[key]


@dataclass
class TaskSpaceTerms:
    f: np.ndarray
    g: np.ndarray
    a: np.ndarray
    b: np.ndarray
    a2: np.ndarray
    b2: np.ndarray
    e12: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray


class TaskSpaceModel:
    """The controller's model of the closed chain, with its own (estimated) parameters.

    Parameters
    ----------
    system: the parameters the controller believes.
    c: rolling constants c_i [m] (Section 2.3).
    branches: elbow branch of each arm (+1/-1), the sign of theta_i2.
    """

    def __init__(self, system: System, c, branches: tuple[int, int]):
        self.system = system
        self.p = system.vector()
        self.c = np.asarray(c, dtype=float)
        self.wrench = np.zeros(NW)  # W of Eq. (6) the model assumes; set per control tick
        self.wrench_dot = np.zeros(NW)  # its rate [N/s, N m/s]
        self.branches = tuple(int(b) for b in branches)
        from controller._casadi import FastFunction

        self.shape = system.ball.shape  # None: the disc of radius R
        model, control = compiled(self.branches, self.shape)
        self._model, self._control = FastFunction(model), FastFunction(control)

    def terms(self, zeta, zeta_dot) -> TaskSpaceTerms:
        x = X.pack(zeta=zeta, zeta_dot=zeta_dot, tau=np.zeros(6), p=self.p, c=self.c,
                   w=self.wrench, w_dot=self.wrench_dot)
        o = self._model(x)
        cos2 = TERMS.get(o, "cos2")
        if np.any(np.abs(cos2) > 1):
            from controller.errors import ReachError

            raise ReachError(f"task-space point out of reach of the arms "
                             f"(cos theta_2 = {cos2.ravel()})")
        return TaskSpaceTerms(*(TERMS.get(o, k) for k in
                                ("f", "g", "a", "b", "a2", "b2", "e12", "q", "qd")))

    def control_terms(self, zeta, zeta_dot, tau):
        """(Phi, L, z3, y2, F1, F2, e12) of Eqs. (22)-(25), numpy arrays."""
        x = X.pack(zeta=zeta, zeta_dot=zeta_dot, tau=tau, p=self.p, c=self.c, w=self.wrench,
                   w_dot=self.wrench_dot)
        o = self._control(x)
        return (CONTROL.get(o, "Phi"), CONTROL.get(o, "L"), CONTROL.get(o, "z3"),
                float(CONTROL.get(o, "y2")[0]), CONTROL.get(o, "F1"), CONTROL.get(o, "F2"),
                CONTROL.get(o, "e12"))

    def q(self, zeta) -> np.ndarray:
        return self.terms(zeta, np.zeros(5)).q

    def contact_direction(self, zeta, zeta_dot=None) -> tuple[np.ndarray, np.ndarray]:
        """e12 (unit P_1 -> P_2) and its rate [1/s] at a task-space point (5,) or a stack
        of them (N, 5), for any shape.

        The contacts are P_i = r_O - h(psi_i) n_i - h'(psi_i) t_i (:mod:`controller.contact`),
        psi_i = phi_i - phi_O + pi. Written as P_2 - P_1 = h_1 (Q_2 - Q_1) with
        Q_1 = -(n_1 + k_1 t_1), Q_2 = -s (n_2 + k_2 t_2), k_i = h'_i / h_i, s = h_2 / h_1:
        the direction does not depend on the positive factor h_1, and for a disc
        (k = 0, s = 1) this is :func:`controller.reference.disc_e12` to the last bit.
        Rates from n_i' = phi_i' t_i, t_i' = -phi_i' n_i and h''.
        """
        z = np.asarray(zeta, dtype=float)
        zd = np.zeros_like(z) if zeta_dot is None else np.asarray(zeta_dot, dtype=float)
        shape = self.system.ball.support
        Q, Qd, hs = [], [], []
        for i in (3, 4):  # any leading axes: a stack of points gives a stack of directions
            n = np.stack([np.cos(z[..., i]), np.sin(z[..., i])], axis=-1)
            t = np.stack([-n[..., 1], n[..., 0]], axis=-1)
            psi, psi_dot = z[..., i] - z[..., 2] + np.pi, zd[..., i] - zd[..., 2]
            h, h1, h2 = (np.asarray(shape.h(psi, k), dtype=float) for k in range(3))
            k, k_dot = h1 / h, (h2 / h - (h1 / h) ** 2) * psi_dot
            hs.append((h, h1 * psi_dot))
            Q.append(n + k[..., None] * t)
            Qd.append(zd[..., i, None] * t + k_dot[..., None] * t - (k * zd[..., i])[..., None] * n)
        (ha, ha_dot), (hb, hb_dot) = hs
        s, s_dot = hb / ha, (hb_dot * ha - hb * ha_dot) / ha**2
        q1, q2 = -Q[0], -(s[..., None] * Q[1])
        q1_dot, q2_dot = -Qd[0], -(s_dot[..., None] * Q[1] + s[..., None] * Qd[1])
        return grasp.e12(q1, q2), grasp.e12_rate(q1, q2, q1_dot, q2_dot)
