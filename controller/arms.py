"""The arms as the controller sees them: Table 1 and the kinematics of :mod:`planner.arms`.

Parameters, kinematics and the recursive Newton-Euler dynamics live once, in
:mod:`planner.arms` (Appendix B, Table 1 of Paljug, Yun, Kumar 1992), written
over a numpy/CasADi-agnostic namespace. Here they are evaluated on CasADi SX so
the plant and the controller's model compile them with exact derivatives, and
the joint-space inertia ``D_i`` and bias ``b_i`` of Eq. (5) are taken from the
same Newton-Euler recursion: ``b = tau(theta, theta_dot, 0)``, column k of ``D``
``= tau(theta, 0, e_k)`` without gravity.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import casadi as ca
import numpy as np

from controller.layout import ARM, PARAMS
from planner import arms as _arms
from planner.arms import DEFAULT_ELBOWS, ArmParams, robot1, robot2
from planner.shapes import Circle, SupportShape

__all__ = ["ArmParams", "Ball", "System", "robot1", "robot2"]

GRAVITY = (0.0, -9.81)
CASADI = SimpleNamespace(cos=ca.cos, sin=ca.sin, sqrt=ca.sqrt, atan2=ca.atan2)


@dataclass(frozen=True)
class Ball:
    """The held object: a disc (ball in the vertical plane) or any smooth convex body.

    radius R [m], mass m_O [kg], inertia M_O about its centre [kg m^2] (default
    (2/3) m R^2, a thin spherical shell such as a soccer ball), friction
    coefficient mu [-] of Eq. (16). ``shape``: the boundary's support function
    (:class:`planner.shapes.SupportShape`); None is the disc of radius R. For
    another shape, ``radius`` is only its mean support radius (what the circle-based
    sensor noise model and link clearance use).
    """

    radius: float = 0.11
    mass: float = 0.43
    inertia: float | None = None
    mu: float = 0.5
    shape: SupportShape | None = None

    @property
    def I(self) -> float:
        return self.inertia if self.inertia is not None else 2.0 / 3.0 * self.mass * self.radius**2

    @property
    def support(self) -> SupportShape:
        """The boundary's support function (a :class:`~planner.shapes.Circle` for a disc)."""
        return self.shape if self.shape is not None else Circle(self.radius)


@dataclass(frozen=True)
class System:
    """Both arms, the ball, gravity and the palm size: everything a model needs."""

    arm1: ArmParams = field(default_factory=robot1)
    arm2: ArmParams = field(default_factory=robot2)
    ball: Ball = field(default_factory=Ball)
    gravity: tuple[float, float] = GRAVITY
    palm_half_length: float = 0.075  # [m]; not in the paper: a palm 15 cm wide
    elbows: tuple[int, int] = DEFAULT_ELBOWS  # sign of theta_2 of each arm

    def vector(self) -> np.ndarray:
        """Parameter vector of the symbolic models (layout :data:`controller.layout.PARAMS`)."""
        b = self.ball
        return PARAMS.pack(arm1=self.arm1.vector(), arm2=self.arm2.vector(), R=[b.radius],
                           m=[b.mass], I=[b.I], g=self.gravity)

    @classmethod
    def from_request(cls, request, palm_half_length: float = 0.075) -> System:
        """The system a validated :class:`planner.models.PlanRequest` describes (any shape)."""
        from planner.models import CircleShape
        from planner.shapes import shape_from_model

        obj = request.object
        if isinstance(obj.shape, CircleShape):
            radius, shape = obj.shape.radius, None
        else:
            shape = shape_from_model(obj.shape)
            try:
                shape.rolling_terms(0.0)  # refuses a shape the rolling series cannot hold
            except ValueError as exc:
                from controller.errors import ScenarioError

                raise ScenarioError("request.object.shape", str(exc)) from None
            radius = shape.mean_radius
        r = request.robots
        return cls(arm1=r.arm1.params(), arm2=r.arm2.params(),
                   ball=Ball(radius=radius, mass=obj.mass, inertia=obj.inertia_value(),
                             mu=request.friction_coefficient, shape=shape),
                   gravity=tuple(request.gravity), palm_half_length=palm_half_length,
                   elbows=(r.arm1.elbow, r.arm2.elbow))


N_PARAMS = PARAMS.size


def unpack(p):
    """Split a parameter vector (numeric or SX) into arm1, arm2 and object dicts (:data:`PARAMS`)."""
    blocks = PARAMS.split(p)

    def arm(v):
        return ARM.split(v)

    return arm(blocks["arm1"]), arm(blocks["arm2"]), {
        "R": blocks["R"][0], "m": blocks["m"][0], "I": blocks["I"][0], "g": blocks["g"]}


# ----------------------------------------------------------------------- kinematics


def _vec(v):
    return ca.vertcat(*v)


def palm_frame(theta, arm):
    """Palm centre E_i [m], outward normal n_i, tangent t_i and phi_i [rad] (SX)."""
    E, n, t, phi = _arms.palm_frame(theta, arm, CASADI)
    return _vec(E), _vec(n), _vec(t), phi


_ARM_DYN = None


def inertia_and_bias(theta, theta_dot, arm, g):
    """D_i (3x3) and b_i (3,) of Eq. (5), from the Newton-Euler recursion of :mod:`planner.arms`.

    b_i = tau(theta, theta_dot, 0) with gravity; column k of D_i = tau(theta, 0, e_k)
    without gravity (exact: tau is affine in theta''). Works on any SX expression
    (through one compiled Function).
    """
    global _ARM_DYN
    if _ARM_DYN is None:
        th, thd = ca.SX.sym("theta", 3), ca.SX.sym("theta_dot", 3)
        pv, gv = ca.SX.sym("arm", ARM.size), ca.SX.sym("g", 2)
        a = ARM.split(pv)
        zero = ca.SX.zeros(3)
        b = _vec(_arms.inverse_dynamics(th, thd, zero, a, gv, xp=CASADI))
        D = ca.horzcat(*[_vec(_arms.inverse_dynamics(th, zero, ca.DM.eye(3)[:, k], a,
                                                     (0.0, 0.0), xp=CASADI))
                         for k in range(3)])
        _ARM_DYN = ca.Function("arm_dynamics", [th, thd, pv, gv], [D, b])
    pv = ca.vertcat(*[arm[k] for k in ARM.shapes])
    return _ARM_DYN(theta, theta_dot, pv, g)


def inverse_kinematics(E, phi, arm, branch):
    """Joint angles that put palm centre at E with orientation phi; and cos theta_2 (SX)."""
    th, c2 = _arms.inverse_kinematics(E, phi, arm, branch, CASADI)
    return _vec(th), c2


# ------------------------------------------------------------------ numeric helpers


def _arm_dict(arm: ArmParams):
    return ARM.split(np.asarray(arm.vector(), dtype=float))


def points_numeric(theta: np.ndarray, arm: ArmParams) -> np.ndarray:
    """(4, 2) array of A_1, A_2, A_3, E for one arm [m]."""
    return np.array(_arms.joint_points(np.asarray(theta, dtype=float), arm.as_dict()), dtype=float)


def link_clearance(theta: np.ndarray, arm: ArmParams, centre: np.ndarray, radius: float) -> float:
    """Smallest gap between links 1 and 2 of an arm and the ball [m] (negative: overlap).

    See :func:`planner.reach.link_clearance` (link 3 ends on the palm, which touches the
    ball by construction, so it is left out).
    """
    return float(link_clearances(np.asarray(theta, dtype=float)[None], arm,
                                 np.asarray(centre, dtype=float)[None], radius)[0])


def link_clearances(theta: np.ndarray, arm: ArmParams, centre: np.ndarray,
                    radius: float) -> np.ndarray:
    """:func:`link_clearance` at N instants at once: theta (N, 3) [rad], centre (N, 2) [m].

    Returns the (N,) gaps [m]; one vectorised :func:`planner.reach.disc_clearance` call.
    """
    from planner.reach import disc_clearance

    th = np.asarray(theta, dtype=float).reshape(-1, 3)
    centres = np.asarray(centre, dtype=float).reshape(-1, 2)
    return disc_clearance(th.T, arm.as_dict(), centres, radius)
