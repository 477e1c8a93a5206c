"""Two planar 3-R arms (PUMA 250s with three joints locked), Appendix B, Table 1.

Parameters, forward and inverse kinematics, Jacobians, and the joint-space
inertia ``D_i`` and bias ``b_i`` of Eq. (5) of Paljug, Yun, Kumar 1992.

Reading of Table 1 (the paper does not spell it out):

- "Center of Mass" is the distance of link j's centre of mass from its proximal
  joint, along the link [m];
- "Link Inertia" is the moment of inertia of link j about its own centre of
  mass, about the joint axis [kg m^2];
- "Friction Constant" is the DAC value of the Coulomb friction at the joint, so
  the friction torque is ``|friction constant / torque constant|`` [N m].

Joint angles are relative: link j of robot i points at ``theta_i1 + ... +
theta_ij`` from the world x axis. The palm is flat, at the distal end of link 3
and perpendicular to it, centred on the link's end ``E_i``; its outward normal
is ``n_i = (cos phi_i, sin phi_i)`` with ``phi_i = theta_i1 + theta_i2 +
theta_i3`` and its tangent ``t_i = (-sin phi_i, cos phi_i)``.

All symbolic functions here take CasADi SX (or numbers) so the plant and the
controller's model can compile them with exact derivatives.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

GRAVITY = (0.0, -9.81)


@dataclass(frozen=True)
class ArmParams:
    """One planar 3-R arm, Table 1 of Appendix B.

    Attributes
    ----------
    base: position of joint 1 in the world [m].
    lengths: link lengths l_1, l_2, l_3 [m].
    masses: link masses [kg].
    com: distance of each link's centre of mass from its proximal joint [m].
    inertia: link inertia about its centre of mass [kg m^2].
    torque_constant: DAC units per N m (sign is the DAC's; only |.| matters here).
    friction_constant: Coulomb friction in DAC units.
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
        """The 14 numbers the symbolic models take: base, l, m, c, I."""
        return [*self.base, *self.lengths, *self.masses, *self.com, *self.inertia]

    def scaled(self, mass: float = 1.0, com: float = 1.0, inertia: float = 1.0) -> ArmParams:
        """A copy with masses, centre-of-mass distances and inertias scaled per link."""
        s = lambda v, k: tuple(float(x) * float(kk) for x, kk in zip(v, np.broadcast_to(k, 3)))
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


@dataclass(frozen=True)
class Ball:
    """The held object: a disc (ball in the vertical plane).

    radius R [m], mass m_O [kg], inertia M_O about its centre [kg m^2] (default
    (2/3) m R^2, a thin spherical shell such as a soccer ball), friction
    coefficient mu [-] of Eq. (16).
    """

    radius: float = 0.11
    mass: float = 0.43
    inertia: float | None = None
    mu: float = 0.5

    @property
    def I(self) -> float:
        return self.inertia if self.inertia is not None else 2.0 / 3.0 * self.mass * self.radius**2


@dataclass(frozen=True)
class System:
    """Both arms, the ball, gravity and the palm size: everything a model needs."""

    arm1: ArmParams = field(default_factory=robot1)
    arm2: ArmParams = field(default_factory=robot2)
    ball: Ball = field(default_factory=Ball)
    gravity: tuple[float, float] = GRAVITY
    palm_half_length: float = 0.075  # [m]; not in the paper: a palm 15 cm wide

    def vector(self) -> np.ndarray:
        """Parameter vector of the symbolic models (layout: see :func:`unpack`)."""
        b = self.ball
        return np.array([*self.arm1.vector(), *self.arm2.vector(),
                         b.radius, b.mass, b.I, *self.gravity], dtype=float)


N_PARAMS = 14 + 14 + 5


def unpack(p):
    """Split a parameter vector (numeric or SX) into arm1, arm2 and object dicts."""

    def arm(o):
        return dict(base=p[o:o + 2], l=p[o + 2:o + 5], m=p[o + 5:o + 8],
                    c=p[o + 8:o + 11], I=p[o + 11:o + 14])

    return arm(0), arm(14), dict(R=p[28], m=p[29], I=p[30], g=p[31:33])


# ----------------------------------------------------------------------- kinematics


def _u(a):
    return ca.vertcat(ca.cos(a), ca.sin(a))


def joint_points(theta, arm):
    """Joints A_1, A_2, A_3 and palm centre E of one arm [m] (list of 2-vectors)."""
    a1 = theta[0]
    a2 = a1 + theta[1]
    a3 = a2 + theta[2]
    l = arm["l"]
    A1 = ca.vertcat(arm["base"][0], arm["base"][1])
    A2 = A1 + l[0] * _u(a1)
    A3 = A2 + l[1] * _u(a2)
    E = A3 + l[2] * _u(a3)
    return [A1, A2, A3, E]


def palm_frame(theta, arm):
    """Palm centre E_i [m], outward normal n_i, tangent t_i and phi_i [rad]."""
    E = joint_points(theta, arm)[3]
    phi = theta[0] + theta[1] + theta[2]
    n = _u(phi)
    t = ca.vertcat(-ca.sin(phi), ca.cos(phi))
    return E, n, t, phi


def link_coms(theta, arm):
    """Centres of mass of the three links [m] and the link angles [rad]."""
    pts = joint_points(theta, arm)
    ang = [theta[0], theta[0] + theta[1], theta[0] + theta[1] + theta[2]]
    return [pts[j] + arm["c"][j] * _u(ang[j]) for j in range(3)], ang


def _inertia_and_bias_sym(theta, theta_dot, arm, g):
    """Joint-space inertia D_i and bias b_i of Eq. (5) (Coriolis, centrifugal, gravity).

    From the Lagrangian: ``b = (dD/dt) theta_dot - d/dtheta (1/2 theta_dot' D
    theta_dot) + dV/dtheta`` with ``V = -sum m_j g . r_cj``.
    """
    coms, ang = link_coms(theta, arm)
    D = ca.SX.zeros(3, 3)
    V = 0
    for j in range(3):
        Jv = ca.jacobian(coms[j], theta)
        Jw = ca.jacobian(ang[j], theta)
        D = D + arm["m"][j] * (Jv.T @ Jv) + arm["I"][j] * (Jw.T @ Jw)
        V = V - arm["m"][j] * (g[0] * coms[j][0] + g[1] * coms[j][1])
    T = 0.5 * ca.dot(theta_dot, D @ theta_dot)
    Dqd = D @ theta_dot
    b = (ca.jtimes(Dqd, theta, theta_dot) - ca.gradient(T, theta) + ca.gradient(V, theta))
    return D, b


_ARM_DYN = None


def inertia_and_bias(theta, theta_dot, arm, g):
    """D_i (3x3) and b_i (3,) of Eq. (5); works on any SX expression (via a compiled Function)."""
    global _ARM_DYN
    if _ARM_DYN is None:
        th = ca.SX.sym("theta", 3)
        thd = ca.SX.sym("theta_dot", 3)
        pv = ca.SX.sym("arm", 14)
        gv = ca.SX.sym("g", 2)
        a = dict(base=pv[0:2], l=pv[2:5], m=pv[5:8], c=pv[8:11], I=pv[11:14])
        D, b = _inertia_and_bias_sym(th, thd, a, gv)
        _ARM_DYN = ca.Function("arm_dynamics", [th, thd, pv, gv], [D, b])
    pv = ca.vertcat(arm["base"], arm["l"], arm["m"], arm["c"], arm["I"])
    return _ARM_DYN(theta, theta_dot, pv, g)


def inverse_kinematics(E, phi, arm, branch):
    """Joint angles that put palm centre at E with orientation phi (analytic, 2-link IK).

    ``branch`` = +1 or -1 picks the sign of theta_2 (elbow up or down).
    """
    W = E - arm["l"][2] * _u(phi)
    dx = W[0] - arm["base"][0]
    dy = W[1] - arm["base"][1]
    l1, l2 = arm["l"][0], arm["l"][1]
    c2 = (dx**2 + dy**2 - l1**2 - l2**2) / (2 * l1 * l2)
    s2 = branch * ca.sqrt(1 - c2**2)
    th2 = ca.atan2(s2, c2)
    th1 = ca.atan2(dy, dx) - ca.atan2(l2 * s2, l1 + l2 * c2)
    th3 = phi - th1 - th2
    return ca.vertcat(th1, th2, th3), c2


# ------------------------------------------------------------------ numeric helpers


def _arm_dict(arm: ArmParams):
    return unpack(np.array([*arm.vector(), *arm.vector(), 0, 0, 0, 0, 0]))[0]


def points_numeric(theta: np.ndarray, arm: ArmParams) -> np.ndarray:
    """(4, 2) array of A_1, A_2, A_3, E for one arm [m]."""
    pts = joint_points([float(x) for x in theta], _arm_dict(arm))
    return np.array([[float(p[0]), float(p[1])] for p in pts])


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from point p to segment ab [m]."""
    ab = b - a
    s = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + s * ab)))


def link_clearance(theta: np.ndarray, arm: ArmParams, centre: np.ndarray, radius: float) -> float:
    """Smallest gap between links 1 and 2 of an arm and the ball [m] (negative: overlap).

    Link 3 ends on the palm, which touches the ball by construction, so it is left out.
    """
    pts = points_numeric(theta, arm)
    return min(segment_distance(centre, pts[j], pts[j + 1]) for j in range(2)) - radius
