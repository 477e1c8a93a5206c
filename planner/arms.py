"""The two planar 3-R arms: Table 1 and their kinematics and dynamics, written once.

Appendix B, Table 1 of Paljug, Yun, Kumar 1992 (PUMA 250s with three joints
locked). Reading of Table 1 (the paper does not spell it out):

- "Center of Mass" is the distance of link j's centre of mass from its proximal
  joint, along the link [m];
- "Link Inertia" is the moment of inertia of link j about its own centre of
  mass, about the joint axis [kg m^2];
- "Friction Constant" is the DAC value of the Coulomb friction at the joint, so
  the friction torque is ``|friction constant / torque constant|`` [N m].

Joint angles are relative: link j points at ``theta_1 + ... + theta_j`` from the
world x axis. The palm is flat, at the distal end of link 3 and perpendicular
to it, centred on the link's end ``E``; its outward normal is
``n = (cos phi, sin phi)`` with ``phi = theta_1 + theta_2 + theta_3``
(Section 2.3) and its tangent ``t = (-sin phi, cos phi)``.

Every function below is written over a namespace ``xp`` of ``cos``, ``sin``,
``sqrt``, ``atan2`` (:data:`NUMPY` here; the controller passes CasADi's), with
2-vectors as ``(x, y)`` pairs, so the planner evaluates them on numpy arrays of
samples and the controller compiles the very same expressions with exact
derivatives. This module imports numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from types import SimpleNamespace
from typing import Any

import numpy as np

NUMPY = SimpleNamespace(cos=np.cos, sin=np.sin, sqrt=np.sqrt, atan2=np.arctan2)

#: Elbow branch of each arm (sign of theta_2) that keeps links 1-2 clear of the ball
#: over the paper's workspace (robot 1 elbow down-left, robot 2 elbow up-right).
DEFAULT_ELBOWS = (-1, 1)


@dataclass(frozen=True)
class ArmParams:
    """One planar 3-R arm, Table 1 of Appendix B.

    Attributes
    ----------
    base : tuple of float
        Position of joint 1 in the world [m].
    lengths : tuple of float
        Link lengths l_1, l_2, l_3 [m].
    masses : tuple of float
        Link masses [kg].
    com : tuple of float
        Distance of each link's centre of mass from its proximal joint [m].
    inertia : tuple of float
        Link inertia about its centre of mass [kg m^2].
    torque_constant : tuple of float
        DAC units per N m (sign is the DAC's; only |.| matters here).
    friction_constant : tuple of float
        Coulomb friction in DAC units.
    """

    base: tuple[float, float]
    lengths: tuple[float, float, float] = (0.203, 0.203, 0.093)
    masses: tuple[float, float, float] = (2.4, 1.1, 0.54)
    com: tuple[float, float, float] = (0.030, 0.060, 0.054)
    inertia: tuple[float, float, float] = (0.145, 0.052, 0.00727)
    torque_constant: tuple[float, float, float] = (103.0, 140.0, -1633.0)
    friction_constant: tuple[float, float, float] = (-116.0, -95.0, -160.0)

    @property
    def friction_torque(self) -> np.ndarray:
        """Coulomb friction torque of each joint [N m]."""
        return np.abs(np.asarray(self.friction_constant) / np.asarray(self.torque_constant))

    @property
    def torque_resolution(self) -> np.ndarray:
        """One DAC count in torque, per joint [N m]."""
        return 1.0 / np.abs(np.asarray(self.torque_constant))

    def vector(self) -> list[float]:
        """Return the 14 numbers the symbolic models take: base, l, m, c, I."""
        return [*self.base, *self.lengths, *self.masses, *self.com, *self.inertia]

    def as_dict(self) -> dict:
        """Return base, l, m, c, I: the form the kinematic functions below read."""
        return {"base": self.base, "l": self.lengths, "m": self.masses, "c": self.com, "I": self.inertia}

    def scaled(self, mass=1.0, com=1.0, inertia=1.0) -> ArmParams:
        """Return a copy with masses, centre-of-mass distances and inertias scaled per link."""
        def s(v, k):
            return tuple(float(x) * float(kk) for x, kk in zip(v, np.broadcast_to(k, 3)))
        return replace(self, masses=s(self.masses, mass), com=s(self.com, com),
                       inertia=s(self.inertia, inertia))


def robot1() -> ArmParams:
    """Robot 1 of Table 1 (carries the wrist force sensor), base at (0, 0)."""
    return ArmParams(base=(0.0, 0.0))


def robot2() -> ArmParams:
    """Robot 2 of Table 1, base at (0.4, 0)."""
    return ArmParams(
        base=(0.4, 0.0),
        lengths=(0.203, 0.203, 0.063),
        masses=(2.4, 1.1, 0.2),
        com=(0.030, 0.060, 0.012),
        inertia=(0.145, 0.052, 0.00527),
        torque_constant=(138.0, 210.0, -980.0),
        friction_constant=(-116.0, -100.0, -105.0),
    )


# ----------------------------------------------------------------------- kinematics


def _u(a, xp):
    return (xp.cos(a), xp.sin(a))


def _perp(v):
    return (-v[1], v[0])


def _add(a, b, k=1.0):
    return (a[0] + k * b[0], a[1] + k * b[1])


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def link_angles(theta):
    """Absolute link angles theta_1, theta_1 + theta_2, theta_1 + theta_2 + theta_3 [rad]."""
    a1 = theta[0]
    a2 = a1 + theta[1]
    return [a1, a2, a2 + theta[2]]


def joint_points(theta, arm, xp=NUMPY):
    """Joints A_1, A_2, A_3 and palm centre E of one arm [m], as (x, y) pairs."""
    ang = link_angles(theta)
    pts = [(arm["base"][0], arm["base"][1])]
    for j in range(3):
        pts.append(_add(pts[-1], _u(ang[j], xp), arm["l"][j]))
    return pts


def palm_frame(theta, arm, xp=NUMPY):
    """Palm centre E [m], outward normal n, tangent t and orientation phi [rad] (Section 2.3)."""
    E = joint_points(theta, arm, xp)[3]
    phi = link_angles(theta)[2]
    n = _u(phi, xp)
    return E, n, _perp(n), phi


def link_coms(theta, arm, xp=NUMPY):
    """Centres of mass of the three links [m] and the link angles [rad]."""
    pts = joint_points(theta, arm, xp)
    ang = link_angles(theta)
    return [_add(pts[j], _u(ang[j], xp), arm["c"][j]) for j in range(3)], ang


def palm_jacobian_columns(theta, arm, xp=NUMPY):
    """Columns of d(E_x, E_y, phi)/d theta: (perp(E - A_k), 1) for joints k = 1..3."""
    pts = joint_points(theta, arm, xp)
    return [(*_perp(_add(pts[3], pts[k], -1.0)), 1.0) for k in range(3)]


def inverse_kinematics(E, phi, arm, branch, xp=NUMPY):
    """Joint angles that put the palm centre at E with orientation phi (analytic).

    The wrist W = E - l_3 n(phi) is reached by the two-link arm in closed form;
    ``branch`` = +1 or -1 picks the sign of theta_2 (elbow). Returns the joint
    angles (three entries) and cos theta_2, which leaves [-1, 1] out of reach.
    """
    l1, l2, l3 = arm["l"][0], arm["l"][1], arm["l"][2]
    dx = E[0] - l3 * xp.cos(phi) - arm["base"][0]
    dy = E[1] - l3 * xp.sin(phi) - arm["base"][1]
    c2 = (dx**2 + dy**2 - l1**2 - l2**2) / (2 * l1 * l2)
    s2 = branch * xp.sqrt(1 - c2**2)
    th2 = xp.atan2(s2, c2)
    th1 = xp.atan2(dy, dx) - xp.atan2(l2 * s2, l1 + l2 * c2)
    return [th1, th2, phi - th1 - th2], c2


# ------------------------------------------------------------------------- dynamics


def inverse_dynamics(theta, theta_dot, theta_ddot, arm, gravity, force=(0.0, 0.0),
                     point=None, xp=NUMPY):
    """Joint torques of Eq. (5) by the recursive Newton-Euler algorithm [N m].

    ``tau = D theta'' + b + J_P' f``: D, b the joint-space inertia and bias of
    Eq. (5) (Coriolis, centrifugal, gravity), and the last term the torque that
    makes the palm push with ``force`` f [N] on the object at ``point`` P (the
    object pushes back with -f there; with the rolling contact there is no
    contact moment). Links are rods about their centres of mass (Table 1).

    Forward pass: link angular rates and the accelerations of the joints and
    centres of mass. Backward pass, for link j, with F_j the force link j - 1
    exerts on link j at A_j and F_4 = f at Q_4 = P:

        F_j   = m_j (a_cj - g) + F_{j+1}
        tau_j = I_j alpha_j + tau_{j+1} - (A_j - C_j) x F_j + (Q_{j+1} - C_j) x F_{j+1}
    """
    ang = link_angles(theta)
    w = link_angles(theta_dot)
    al = link_angles(theta_ddot)
    pts = joint_points(theta, arm, xp)
    acc_joint = (0.0, 0.0)
    acc_com, com = [], []
    for j in range(3):
        u = _u(ang[j], xp)
        tang = _perp(u)
        radial = (al[j] * tang[0] - w[j] ** 2 * u[0], al[j] * tang[1] - w[j] ** 2 * u[1])
        acc_com.append(_add(acc_joint, radial, arm["c"][j]))
        com.append(_add(pts[j], u, arm["c"][j]))
        acc_joint = _add(acc_joint, radial, arm["l"][j])
    F_next = force
    Q_next = pts[3] if point is None else point
    tau_next: Any = 0.0  # a float, an array or a CasADi expression (xp)
    tau: list[Any] = [None, None, None]
    for j in (2, 1, 0):
        m = arm["m"][j]
        F = (m * (acc_com[j][0] - gravity[0]) + F_next[0],
             m * (acc_com[j][1] - gravity[1]) + F_next[1])
        tau[j] = (arm["I"][j] * al[j] + tau_next
                  - _cross(_add(pts[j], com[j], -1.0), F)
                  + _cross(_add(Q_next, com[j], -1.0), F_next))
        F_next, Q_next, tau_next = F, pts[j], tau[j]
    return tau


def palm_acceleration_bias(theta, theta_dot, arm, xp=NUMPY):
    """(J_dot theta_dot) of the palm map (E, phi): the palm's acceleration with theta'' = 0."""
    ang = link_angles(theta)
    w = link_angles(theta_dot)
    ax = ay = 0.0
    for j in range(3):
        u = _u(ang[j], xp)
        ax = ax - arm["l"][j] * w[j] ** 2 * u[0]
        ay = ay - arm["l"][j] * w[j] ** 2 * u[1]
    return (ax, ay, 0.0)
