"""Nonlinear dynamic state feedback, Section 3.2 of Paljug, Yun, Kumar 1992.

State ``x = (zeta, zeta_dot, tau)`` with the torques as states, ``u = tau_dot``
(Eq. (21)); outputs ``y1 = zeta`` (relative degree 3) and ``y2 = e12' F_1``
(relative degree 1), Eqs. (22)-(23). The feedback ``u = alpha + beta v`` of
Eq. (24) solves Eq. (25),

    Phi u = v - [L_xi^3 y1; L_xi y2],   Phi = [L_eta L_xi^2 y1; L_eta y2] = [g; e12' b],

and leaves the linear decoupled chains of Eqs. (26)-(28): ``y1''' = v1``,
``y2' = v2``. The outer loop places the poles (Section 5): ``(s + 10)^3`` for
each position output and ``s + 10`` for the force,

    v1 = y1d''' + k2 (y1d'' - z3) + k1 (y1d' - z2) + k0 (y1d - z1),  (k0, k1, k2) = (1000, 300, 30)
    v2 = y2d'   + kf (y2d - y2),                                      kf = 10 [1/s]

The Lie derivatives come from the compiled model (:mod:`controller.task_space`,
exact forward-mode AD). A singular or ill-conditioned ``Phi`` raises
:class:`DecouplingError` instead of producing a blow-up.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca
import numpy as np

from controller.errors import ControllerError, DecouplingError  # noqa: F401 (re-exported)
from controller.task_space import TaskSpaceModel


def _no_phi(v):
    v = v.copy()
    v[3:] = 0.0
    return v


def _wrap(e):
    e = e.copy()
    e[2:] = (e[2:] + np.pi) % (2 * np.pi) - np.pi
    return e


def _ca_wrap(e):
    m = ca.fmod(e[2:] + np.pi, 2 * np.pi)  # numpy's % (floor) from C's fmod (trunc)
    return ca.vertcat(e[0:2], ca.if_else(m < 0, m + 2 * np.pi, m) - np.pi)


#: The operations :meth:`NonlinearController.law` needs, on numpy arrays and on CasADi SX.
NUMPY = SimpleNamespace(no_phi=_no_phi, wrap=_wrap, solve=np.linalg.solve,
                        cat=lambda a, b: np.r_[a, b])
CASADI = SimpleNamespace(no_phi=lambda v: ca.vertcat(v[0:3], ca.DM.zeros(2)), wrap=_ca_wrap,
                         solve=ca.solve, cat=ca.vertcat)


def poles_to_gains(pole: float = -10.0) -> tuple[float, float, float]:
    """(k0, k1, k2) of s^3 + k2 s^2 + k1 s + k0 = (s - pole)^3."""
    a = -pole
    return a**3, 3 * a**2, 3 * a


@dataclass
class Reference:
    """Set-points at one control instant.

    zeta_d, zeta_d_dot, zeta_d_ddot, zeta_d_dddot: (5,) desired task-space
    trajectory and derivatives; y2_d [N], y2_d_dot [N/s]: desired e12' F_1.
    """

    zeta_d: np.ndarray
    zeta_d_dot: np.ndarray
    zeta_d_ddot: np.ndarray
    zeta_d_dddot: np.ndarray
    y2_d: float
    y2_d_dot: float = 0.0


@dataclass
class ControlOutput:
    u: np.ndarray  # tau_dot [N m / s]
    z3: np.ndarray  # model zeta_ddot [m/s^2, rad/s^2]
    y2: float  # e12' F_1 used in the force loop [N]
    y2_model: float
    F1: np.ndarray  # model F_1 [N]
    F2: np.ndarray
    e12: np.ndarray
    condition: float


class NonlinearController:
    """Section 3.2 controller on a :class:`TaskSpaceModel` (the controller's estimates).

    Parameters
    ----------
    model: the controller's task-space model.
    position_pole, force_pole: closed-loop poles [1/s] (Section 5: -10 and -10).
    feedforward_phi: feed the planned phi_1, phi_2 derivatives forward. Off, only
        the object trajectory's derivatives are fed forward, as in the paper
        (Figure 8's lag).
    max_condition: largest accepted condition number of Phi.
    position_integral: add the integral of the position error to the outer loop
        (four poles at ``position_pole``). Not in the paper (whose position loop is
        the third-order chain of Eq. (27)); it removes the steady error that
        model-parameter errors leave, an option for the experiment scenario.
    """

    def __init__(self, model: TaskSpaceModel, position_pole: float = -10.0,
                 force_pole: float = -10.0, feedforward_phi: bool = False,
                 max_condition: float = 1e9, position_integral: bool = False):
        self.model = model
        self.k0, self.k1, self.k2 = poles_to_gains(position_pole)
        self.ki = 0.0
        self.integral = np.zeros(5)
        if position_integral:  # not in the paper: (s - pole)^4 with the error's integral
            a = -position_pole
            self.ki, self.k0, self.k1, self.k2 = a**4, 4 * a**3, 6 * a**2, 4 * a
        self.kf = -force_pole
        self.feedforward_phi = feedforward_phi
        self.max_condition = max_condition

    def decoupling(self, zeta, zeta_dot, tau, t: float | None = None):
        Phi, L, z3, y2, F1, F2, e12 = self.model.control_terms(zeta, zeta_dot, tau)
        cond = float(np.linalg.cond(Phi))
        if not np.isfinite(cond) or cond > self.max_condition:
            raise DecouplingError(cond, self.max_condition, t)
        return Phi, L, z3, y2, F1, F2, e12, cond

    def __call__(self, zeta, zeta_dot, tau, ref: Reference, y2_measured: float | None = None,
                 t: float | None = None, dt: float = 0.0) -> ControlOutput:
        """u = tau_dot of Eqs. (24)-(25) with the pole-placing outer loop."""
        Phi, L, z3, y2m, F1, F2, e12, cond = self.decoupling(zeta, zeta_dot, tau, t)
        y2 = y2m if y2_measured is None else y2_measured
        u, self.integral = self.law(Phi, L, z3, zeta, zeta_dot, ref, y2, self.integral, dt)
        return ControlOutput(u, z3, y2, y2m, F1, F2, e12, cond)

    def gains(self) -> np.ndarray:
        """(k0, k1, k2, ki, kf) of the outer loop [1/s^3, 1/s^2, 1/s, 1/s^4, 1/s]."""
        return np.array([self.k0, self.k1, self.k2, self.ki, self.kf])

    def law(self, Phi, L, z3, zeta, zeta_dot, ref: Reference, y2, integral, dt, xp=None,
            gains=None):
        """The outer loop of Eq. (27) and the feedback of Eqs. (24)-(25).

        Returns u = tau_dot [N m/s] and the next integral of the position error. ``xp``:
        :data:`NUMPY` (default) or :data:`CASADI`, so the compiled loop
        (:mod:`controller.compiled_step`) is this law on symbols; ``gains``: (k0, k1, k2,
        ki, kf), default this controller's.
        """
        xp = NUMPY if xp is None else xp
        k0, k1, k2, ki, kf = self.gains() if gains is None else gains
        zd, zdd, zddd = ref.zeta_d_dot, ref.zeta_d_ddot, ref.zeta_d_dddot
        if not self.feedforward_phi:
            zd, zdd, zddd = xp.no_phi(zd), xp.no_phi(zdd), xp.no_phi(zddd)
        e0 = xp.wrap(ref.zeta_d - zeta)  # angles wrapped to [-pi, pi)
        v1 = zddd + k2 * (zdd - z3) + k1 * (zd - zeta_dot) + k0 * e0  # Eq. (27)
        if self.ki:
            v1 = v1 + ki * integral
            integral = integral + dt * e0
        v2 = ref.y2_d_dot + kf * (ref.y2_d - y2)  # Eq. (27), force chain
        return xp.solve(Phi, xp.cat(v1, v2) - L), integral  # Eqs. (24)-(25)

    def holding_torque(self, zeta, y2_target: float, zeta_dot=None,
                       zeta_ddot=None) -> np.ndarray:
        """Torques that give zeta'' = zeta_ddot (default 0: hold at rest) at (zeta, zeta_dot)
        with e12' F_1 = y2_target [N m].

        Solves ``f + g tau = zeta_ddot`` (Eq. (7)) and ``e12' (a + b tau) = y2_target``
        (Eq. (8)): the same matrix Phi of Eq. (25).
        """
        zd = np.zeros(5) if zeta_dot is None else np.asarray(zeta_dot, dtype=float)
        zdd = np.zeros(5) if zeta_ddot is None else np.asarray(zeta_ddot, dtype=float)
        T = self.model.terms(zeta, zd)
        Phi = np.vstack([T.g, T.e12 @ T.b])
        return np.linalg.solve(Phi, np.r_[zdd - T.f, y2_target - T.e12 @ T.a])
