"""Contact locations on a circle: the closed form of Figure 6 (Paljug, Yun, Kumar 1992).

Equal load sharing and e_12 perpendicular to f_r solve Eqs. (31)-(34) wherever
m_r = 0, vectorised over samples, with exact time derivatives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.plane import angle_with_rates, perp, unit


@dataclass
class ContactPlan:
    """Planned palm orientations (with rates) and normal forces, per sample."""

    phi1: np.ndarray  # [rad]
    phi2: np.ndarray
    phi1_dot: np.ndarray  # [rad/s]
    phi2_dot: np.ndarray
    phi1_ddot: np.ndarray  # [rad/s^2]
    phi2_ddot: np.ndarray
    force1: np.ndarray  # |f_1| along n_1 [N] (nan where no exact solution)
    force2: np.ndarray
    exact: np.ndarray  # bool: Eqs. (31)-(34) hold at the sample
    singular: np.ndarray | None = None  # bool: f_r vanishes or reverses (see singular_resultant)


def singular_resultant(f_r: np.ndarray, f_cc: np.ndarray) -> np.ndarray:
    """Flag the samples where the rule "e12 perpendicular to f_r" (Figure 6) breaks down.

    Where f_r vanishes (|f_r| < 1e-9 (1 N + f_cc^d)) or turns by more than 45 degrees
    between neighbouring samples (it passes through zero, e.g. weightless oscillation),
    the planned contacts jump: such samples are flagged, not passed off as ok.
    """
    norm = np.linalg.norm(f_r, axis=1)
    out = norm < 1e-9 * (1.0 + f_cc)
    if len(f_r) > 1:
        cos = np.einsum("ij,ij->i", f_r[1:], f_r[:-1]) / np.maximum(norm[1:] * norm[:-1], 1e-300)
        turn = cos < np.cos(np.pi / 4)
        out[1:] |= turn
        out[:-1] |= turn
    return out


def _branch(phi1: np.ndarray, phi2: np.ndarray):
    """Continuous angles: phi1 near 0 (robot 1 on the left), phi2 near pi."""
    phi1 = np.unwrap(phi1)
    phi2 = np.unwrap(phi2)
    phi1 = phi1 - 2 * np.pi * np.round(phi1[0] / (2 * np.pi))
    phi2 = phi2 - 2 * np.pi * np.floor(phi2[0] / (2 * np.pi))
    return phi1, phi2


def circle_closed_form(f_r, f_cc) -> ContactPlan:
    """Figure 6: equal load sharing and e_12 perpendicular to f_r.

    f_1 = f_r / 2 + f_cc u,  f_2 = f_r / 2 - f_cc u,  u = R(-90 deg) f_r / |f_r|,
    so f_1 . e_12 = -f_2 . e_12 = f_cc (Eqs. (33)-(34) with equality) and every
    force passes through the centre (Eq. (32) with m_r = 0). The normals are
    the force directions, phi_i = atan2(f_i).

    Where |f_r| vanishes (weightless and unaccelerated), u = (1, 0): the palms face
    each other horizontally.

    Parameters
    ----------
    f_r : tuple of numpy.ndarray
        (f_r, f_r_dot, f_r_ddot), each (N, 2) [N, N/s, N/s^2].
    f_cc : tuple of numpy.ndarray
        (f_cc^d, its first and second time derivatives), each (N,) [N, N/s, N/s^2].

    Returns
    -------
    ContactPlan
        Palm orientations phi_1, phi_2 [rad] with their rates, and normal forces [N].
    """
    r, r_dot, r_ddot = f_r
    c, c_dot, c_ddot = f_cc
    norm = np.linalg.norm(r, axis=1)
    small = norm < 1e-12
    safe = np.where(small[:, None], np.array([0.0, 1.0]), r)
    beta, beta_dot, beta_ddot = angle_with_rates(safe, np.where(small[:, None], 0, r_dot),
                                                 np.where(small[:, None], 0, r_ddot))
    e = unit(beta)  # f_r / |f_r|
    ep = perp(e)
    e_dot = beta_dot[:, None] * ep
    e_ddot = beta_ddot[:, None] * ep - (beta_dot**2)[:, None] * e

    def minus_perp(v):  # R(-90 deg)
        return np.stack([v[..., 1], -v[..., 0]], axis=-1)

    u, u_dot, u_ddot = minus_perp(e), minus_perp(e_dot), minus_perp(e_ddot)
    out = []
    for sign in (1.0, -1.0):
        f = 0.5 * r + sign * c[:, None] * u
        f_dot = 0.5 * r_dot + sign * (c_dot[:, None] * u + c[:, None] * u_dot)
        f_ddot = 0.5 * r_ddot + sign * (
            c_ddot[:, None] * u + 2 * c_dot[:, None] * u_dot + c[:, None] * u_ddot
        )
        out.append((angle_with_rates(f, f_dot, f_ddot), np.linalg.norm(f, axis=1)))
    (p1, p1d, p1dd), F1 = out[0]
    (p2, p2d, p2dd), F2 = out[1]
    p1, p2 = _branch(p1, p2)
    return ContactPlan(p1, p2, p1d, p2d, p1dd, p2dd, F1, F2, np.ones(len(c), dtype=bool))
