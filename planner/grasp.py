"""Grasp physics of two contacts, written once for the planner and the controller.

Pure numpy, no solver. Every function takes single vectors (2,) or stacks of
them (N, 2) alike; forces are those of each palm on the object, in the world
frame. Equations are those of Paljug, Yun, Kumar 1992:

* ``e12``: unit vector from contact P_1 to P_2 (Section 3.1);
* ``interaction_force``: f_I = (f_1 - f_2) . e12, Eq. (18);
* ``critical_force``: f_cc = min{e12 . f_1, -e12 . f_2}, Eq. (19) (= Eq. (20));
* ``friction_angles``: signed angle of each force from its normal (Eq. (16) holds
  while |angle| <= atan mu);
* ``force_closure``: Eq. (17);
* ``resultant``: the f_r, m_r the palms must supply, Eqs. (29)-(30) from Eq. (6);
* ``f1_e12_setpoint`` and its rate: the desired f_1 . e12 of Eqs. (37)-(38).
"""

from __future__ import annotations

import numpy as np


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def e12(p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """Return the unit vector e12 from contact point P_1 to P_2 [-], shape (..., 2)."""
    d = np.asarray(p2, dtype=float) - np.asarray(p1, dtype=float)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def e12_rate(p1, p2, p1_dot, p2_dot) -> np.ndarray:
    """Time derivative of e12 [1/s]: (I - e12 e12') (P_2' - P_1') / |P_2 - P_1|."""
    d = np.asarray(p2, dtype=float) - np.asarray(p1, dtype=float)
    d_dot = np.asarray(p2_dot, dtype=float) - np.asarray(p1_dot, dtype=float)
    e = e12(p1, p2)
    return (d_dot - _dot(e, d_dot)[..., None] * e) / np.linalg.norm(d, axis=-1, keepdims=True)


def interaction_force(f1: np.ndarray, f2: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Interaction (squeeze) force f_I = (f_1 - f_2) . e12 [N], Eq. (18)."""
    return _dot(np.asarray(f1) - np.asarray(f2), e)  # Eq. (18)


def critical_force(f1: np.ndarray, f2: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Critical contact force f_cc = min{e12 . f_1, -e12 . f_2} [N], Eq. (19).

    The smaller of the two contacts' squeeze components: the one that first
    leaves its friction cone when the squeeze drops (Section 3.1).
    """
    return np.minimum(_dot(f1, e), -_dot(f2, e))  # Eq. (19)


def friction_angles(f: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Signed angle from the inward normal n to the force f, counter-clockwise [rad].

    Eq. (16) (Coulomb) holds while its magnitude is at most atan(mu).
    """
    return np.arctan2(_cross(n, f), _dot(n, f))


def cone_angles(f: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Unsigned angle between a force f and its unit inward normal n, in 2D or 3D [rad].

    ``atan2(|f_t|, f.n)`` with f_t the tangential part: Eq. (16) holds while it is at
    most atan(mu); in the plane it is ``|friction_angles(f, n)|``.
    """
    f, n = np.asarray(f, dtype=float), np.asarray(n, dtype=float)
    fn = _dot(f, n)
    return np.arctan2(np.linalg.norm(f - fn[..., None] * n, axis=-1), fn)  # Eq. (16)


def force_closure(e: np.ndarray, n1: np.ndarray, n2: np.ndarray, mu: float) -> np.ndarray:
    """Eq. (17): acos(e12 . n_1) <= atan mu and acos(-e12 . n_2) <= atan mu (bool)."""
    cone = np.arctan(mu)
    return (np.arccos(np.clip(_dot(e, n1), -1, 1)) <= cone) & (
        np.arccos(np.clip(-_dot(e, n2), -1, 1)) <= cone)  # Eq. (17)


def resultant_force(mass, accel, gravity, w_f):
    """f_r = m_O (r_O'' - g) - w_f [N], Eq. (29): the force the palms must supply.

    ``accel`` (..., 2) [m/s^2], ``gravity`` (2,) [m/s^2], ``w_f`` (..., 2) the external
    force besides gravity [N]. Its k-th time derivative is the same formula with the
    (k + 2)-th pose derivative, zero gravity and the k-th derivative of w_f.
    """
    return mass * (np.asarray(accel) - np.asarray(gravity)) - np.asarray(w_f)  # Eq. (29)


def resultant(mass: float, inertia: float, gravity, pose_d, wrench_d):
    """f_r and m_r the palms must supply, with their first two time derivatives.

    In the plane Eq. (6) reads m_O (r_O'' - g) = f_1 + f_2 + w_f and
    I_O phi_O'' = m_1 + m_2 + w_m (b_O = 0: omega x M omega vanishes), so

        f_r = m_O (r_O'' - g) - w_f                                   Eq. (29)
        m_r = I_O phi_O'' - w_m   (about the centre of mass)          Eq. (30)

    Parameters
    ----------
    mass : float
        Object mass m_O [kg].
    inertia : float
        Object inertia I_O about its centre of mass [kg m^2].
    gravity : array_like
        Gravitational acceleration g, (2,) [m/s^2].
    pose_d : sequence of numpy.ndarray
        Pose derivatives 0..4, each (N, 3) [m, rad, ... per s^k].
    wrench_d : sequence of numpy.ndarray
        External wrench W = (w_f [N], w_m [N m]) and its derivatives 0..2, each (N, 3).

    Returns
    -------
    f_r : tuple of numpy.ndarray
        (f_r, f_r_dot, f_r_ddot), each (N, 2) [N, N/s, N/s^2], Eq. (29).
    m_r : tuple of numpy.ndarray
        (m_r, m_r_dot, m_r_ddot), each (N,) [N m, N m/s, N m/s^2], Eq. (30).
    """
    g = np.asarray(gravity, dtype=float)
    f_r = tuple(resultant_force(mass, pose_d[k + 2][:, :2], g if k == 0 else 0.0 * g,
                                wrench_d[k][:, :2]) for k in range(3))
    m_r = tuple(inertia * pose_d[k + 2][:, 2] - wrench_d[k][:, 2] for k in range(3))  # Eq. (30)
    return f_r, m_r


def f1_e12_setpoint(f_cc_d, f_r, e: np.ndarray):
    """Desired f_1 . e12 for a desired critical force f_cc^d [N], Eqs. (37)-(38).

    With s = (m_O r_t'' - w_f) . e12 = f_r . e12 (Eq. (36); f_r of Eq. (29), w_f
    including gravity m_O g and any external force):

        f_1^d . e12 = f_cc^d + |s| / 2 + s / 2                         Eq. (38)

    Parameters
    ----------
    f_cc_d : float or numpy.ndarray
        Desired critical force f_cc^d [N], scalar or (N,).
    f_r : numpy.ndarray
        The resultant m_O^d r_t^d'' - w_f^d [N], (2,) or (N, 2).
    e : numpy.ndarray
        Unit vector e12 from contact 1 to contact 2 [-], (2,) or (N, 2).

    Returns
    -------
    float or numpy.ndarray
        f_1^d . e12 [N], scalar or (N,).
    """
    s = _dot(f_r, e)
    return f_cc_d + 0.5 * np.abs(s) + 0.5 * s  # Eq. (38)


def f1_e12_setpoint_rate(f_cc_d_dot, f_r, f_r_dot, e, e_dot):
    """Time derivative of Eq. (38) along the desired motion [N/s].

    ds/dt = f_r' . e12 + f_r . e12'; d/dt (|s| + s) / 2 = ds/dt where s > 0, else 0
    (Eq. (38) has a kink at s = 0, where the critical contact changes; the
    one-sided rate is used there).
    """
    s = _dot(f_r, e)
    ds = _dot(f_r_dot, e) + _dot(f_r, e_dot)
    return f_cc_d_dot + np.where(s > 0, ds, 0.0)
