"""The resultant the palms must supply, Eqs. (6) and (29)-(30).

In the plane the object's equation of motion, Eq. (6), reads

    m_O (r_O_ddot - g) = f_1 + f_2 + w_f,     I_O phi_O_ddot = m_1 + m_2 + w_m

(b_O = 0: omega x M omega vanishes for planar rotation), so the palms must supply

    f_r = m_O (r_O_ddot - g) - w_f                                       Eq. (29)
    m_r = I_O phi_O_ddot - w_m   (about the centre of mass)              Eq. (30)

with the time derivatives that follow from those of the trajectory and of W.
"""

from __future__ import annotations

import numpy as np


def resultant(mass: float, inertia: float, gravity, pose_d, wrench_d):
    """f_r and m_r with their first two time derivatives.

    Parameters
    ----------
    mass: m_O [kg]; inertia: I_O [kg m^2]; gravity: (2,) [m/s^2].
    pose_d: pose derivatives 0..4, each (N, 3) [m, rad, ... per s^k].
    wrench_d: external wrench derivatives 0..2, each (N, 3) [N, N m, ... per s^k].

    Returns
    -------
    (f_r, f_r_dot, f_r_ddot) each (N, 2), (m_r, m_r_dot, m_r_ddot) each (N,).
    """
    g = np.asarray(gravity, dtype=float)
    f_r = (
        mass * (pose_d[2][:, :2] - g) - wrench_d[0][:, :2],  # Eq. (29)
        mass * pose_d[3][:, :2] - wrench_d[1][:, :2],
        mass * pose_d[4][:, :2] - wrench_d[2][:, :2],
    )
    m_r = tuple(inertia * pose_d[k + 2][:, 2] - wrench_d[k][:, 2] for k in range(3))  # Eq. (30)
    return f_r, m_r
