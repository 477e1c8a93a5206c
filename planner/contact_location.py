"""Contact-location (rolling) planning, Section 4 of Paljug, Yun, Kumar (1992).

Given the resultant f_r, m_r that the palms must supply (Eqs. (29)-(30)), choose
the contact points so that each contact force lies along its contact normal
(zero friction angle, the centre of the friction cone), with the critical
contact carrying the desired critical contact force:

    |f_1| n_1(s_1) + |f_2| n_2(s_2) = f_r                                  Eq. (31)
    rho_1(s_1) x |f_1| n_1 + rho_2(s_2) x |f_2| n_2 = m_r                  Eq. (32)
    f_1 . e_12(s_1, s_2) = f_cc^d                                          Eq. (33)
    -f_2 . e_12(s_1, s_2) >= f_cc^d                                        Eq. (34)

Eq. (34) is printed as ``f_2 . e_12 >= f_cc^d``; Eq. (19) makes clear that the
component of f_2 along e_12 is negative, so the sign is restored here.

The contact coordinate s_i is replaced by psi_i, the angle of the outward
normal in the body frame (see :mod:`planner.shapes`); with flat palms the palm
orientation is then phi_i = phi_O + psi_i - pi (the inward normal direction).

* Circle: closed form of Figure 6 (equal load sharing, e_12 perpendicular to
  f_r), vectorised over samples, with exact time derivatives.
* Other convex shapes: Newton's method on (31)-(33) for (phi_1, phi_2, |f_1|,
  |f_2|), vectorised across samples, then continuation along the trajectory
  (warm start from the neighbouring converged sample) for samples the batch
  pass missed. Where no root exists (a circle with m_r != 0, as the paper
  notes) the contact pair that minimises the larger friction angle is used
  and the sample is flagged ``no_exact_solution``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from planner.shapes import Circle, SupportShape

NEWTON_TOL = 1e-12  # residual [N]
NEWTON_MAX_ITER = 50


def perp(v: np.ndarray) -> np.ndarray:
    """Rotate 2D vectors (..., 2) by +90 degrees."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def unit(angle: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def rotate(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def angle_with_rates(v, v_dot, v_ddot):
    """theta = atan2(v), theta_dot, theta_ddot for 2D vector signals (N, 2)."""
    r2 = np.einsum("ij,ij->i", v, v)
    c1 = cross2(v, v_dot)
    theta = np.arctan2(v[:, 1], v[:, 0])
    theta_dot = c1 / r2
    theta_ddot = cross2(v, v_ddot) / r2 - 2.0 * c1 * np.einsum("ij,ij->i", v, v_dot) / r2**2
    return theta, theta_dot, theta_ddot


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

    Parameters
    ----------
    f_r: tuple (f_r, f_r_dot, f_r_ddot) of (N, 2) arrays [N, N/s, N/s^2].
    f_cc: tuple (f_cc, f_cc_dot, f_cc_ddot) of (N,) arrays.

    Where |f_r| vanishes (weightless and unaccelerated), u = (1, 0): the palms face
    each other horizontally.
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


# ----------------------------------------------------------------------------- general shapes


def contact_geometry(shape: SupportShape, phi, phi_o):
    """Inward normal n, contact offset rho = P - r_O and d rho / d phi, for palm angle phi."""
    psi = phi - phi_o + np.pi
    n = unit(phi)
    rho = rotate(shape.boundary(psi), phi_o)
    drho = rotate(shape.boundary_dpsi(psi), phi_o)
    return n, rho, drho, psi


def residual_and_jacobian(shape: SupportShape, z, f_r, m_r, f_cc, phi_o):
    """Residual of Eqs. (31)-(33) and its Jacobian in z = (phi_1, phi_2, F_1, F_2).

    Shapes: z (N, 4), f_r (N, 2), m_r, f_cc, phi_o (N,). Returns r (N, 4), J (N, 4, 4).
    """
    phi1, phi2, F1, F2 = z.T
    n1, rho1, drho1, psi1 = contact_geometry(shape, phi1, phi_o)
    n2, rho2, drho2, psi2 = contact_geometry(shape, phi2, phi_o)
    d = rho2 - rho1
    dn = np.linalg.norm(d, axis=1)
    e = d / dn[:, None]
    r = np.empty((len(z), 4))
    r[:, :2] = F1[:, None] * n1 + F2[:, None] * n2 - f_r  # Eq. (31)
    r[:, 2] = F1 * shape.h(psi1, 1) + F2 * shape.h(psi2, 1) - m_r  # Eq. (32): rho x n = h'(psi)
    r[:, 3] = F1 * np.einsum("ij,ij->i", n1, e) - f_cc  # Eq. (33)

    J = np.zeros((len(z), 4, 4))
    J[:, :2, 0] = F1[:, None] * perp(n1)
    J[:, :2, 1] = F2[:, None] * perp(n2)
    J[:, :2, 2] = n1
    J[:, :2, 3] = n2
    J[:, 2, 0] = F1 * shape.h(psi1, 2)
    J[:, 2, 1] = F2 * shape.h(psi2, 2)
    J[:, 2, 2] = shape.h(psi1, 1)
    J[:, 2, 3] = shape.h(psi2, 1)

    def de_dphi(dd):  # derivative of e = d / |d| for a change dd of d
        return (dd - np.einsum("ij,ij->i", e, dd)[:, None] * e) / dn[:, None]

    J[:, 3, 0] = F1 * (np.einsum("ij,ij->i", perp(n1), e) + np.einsum("ij,ij->i", n1, de_dphi(-drho1)))
    J[:, 3, 1] = F1 * np.einsum("ij,ij->i", n1, de_dphi(drho2))
    J[:, 3, 2] = np.einsum("ij,ij->i", n1, e)
    return r, J


def _newton(shape, z0, f_r, m_r, f_cc, phi_o):
    """Damped Newton, vectorised over samples. Returns z, converged mask, residual norm."""
    z = z0.copy()
    r, J = residual_and_jacobian(shape, z, f_r, m_r, f_cc, phi_o)
    res = np.linalg.norm(r, axis=1)
    for _ in range(NEWTON_MAX_ITER):
        active = res > NEWTON_TOL
        if not active.any():
            break
        Ja, ra = J[active], r[active]
        ok = np.abs(np.linalg.det(Ja)) > 1e-300
        step = np.zeros_like(ra)
        if ok.any():
            step[ok] = np.linalg.solve(Ja[ok], -ra[ok][..., None])[..., 0]
        # Backtracking: halve the step until the residual decreases (vectorised).
        za = z[active]
        best_z, best_res = za.copy(), res[active].copy()
        alpha = np.ones(len(za))
        for _ls in range(12):
            trial = za + alpha[:, None] * step
            rt, _ = residual_and_jacobian(
                shape, trial, f_r[active], m_r[active], f_cc[active], phi_o[active]
            )
            rn = np.linalg.norm(rt, axis=1)
            better = np.isfinite(rn) & (rn < best_res)
            best_z[better], best_res[better] = trial[better], rn[better]
            pending = ~better & (alpha > 1e-3)
            if not pending.any():
                break
            alpha = np.where(pending, alpha * 0.5, alpha)
        z[active] = best_z
        r, J = residual_and_jacobian(shape, z, f_r, m_r, f_cc, phi_o)
        res = np.linalg.norm(r, axis=1)
    converged = (res <= 1e-10) & (z[:, 2] > 0) & (z[:, 3] > 0)
    return z, converged, res


def _eq34_holds(shape, z, f_cc, phi_o, tol=1e-9):
    n1, rho1, *_ = contact_geometry(shape, z[:, 0], phi_o)
    n2, rho2, *_ = contact_geometry(shape, z[:, 1], phi_o)
    d = rho2 - rho1
    e = d / np.linalg.norm(d, axis=1)[:, None]
    return -z[:, 3] * np.einsum("ij,ij->i", n2, e) >= f_cc - tol  # Eq. (34), sign restored


def forces_at_contacts(shape, phi1, phi2, f_r, m_r, f_cc, phi_o, critical: int = 0):
    """The unique forces at given contacts: balance (29)-(30) and f_crit . e12 = f_cc.

    Returns f1, f2 (N, 2), e12 (N, 2). ``critical`` 0 imposes f_1.e12 = f_cc, 1
    imposes -f_2.e12 = f_cc.
    """
    n = len(phi1)
    _, rho1, *_ = contact_geometry(shape, phi1, phi_o)
    _, rho2, *_ = contact_geometry(shape, phi2, phi_o)
    d = rho2 - rho1
    e = d / np.linalg.norm(d, axis=1)[:, None]
    A = np.zeros((n, 4, 4))
    A[:, 0, 0] = A[:, 1, 1] = A[:, 0, 2] = A[:, 1, 3] = 1.0
    A[:, 2, 0], A[:, 2, 1] = -rho1[:, 1], rho1[:, 0]
    A[:, 2, 2], A[:, 2, 3] = -rho2[:, 1], rho2[:, 0]
    if critical == 0:
        A[:, 3, :2] = e
    else:
        A[:, 3, 2:] = -e
    b = np.column_stack([f_r, m_r, f_cc])
    x = np.linalg.solve(A, b[..., None])[..., 0]
    return x[:, :2], x[:, 2:], e


def friction_angles(f, n):
    """Signed angle from the normal n to the force f [rad]."""
    return np.arctan2(cross2(n, f), np.einsum("ij,ij->i", n, f))


def _minimax_contacts(shape, z0, f_r, m_r, f_cc, phi_o):
    """Contacts minimising max(|alpha_1|, |alpha_2|) where Eqs. (31)-(34) have no root."""

    def angles(p, critical):
        f1, f2, e = forces_at_contacts(
            shape, p[:1], p[1:2], f_r[None], np.array([m_r]), np.array([f_cc]),
            np.array([phi_o]), critical,
        )
        a1 = friction_angles(f1, unit(p[:1]))[0]
        a2 = friction_angles(f2, unit(p[1:2]))[0]
        other = (-f2 @ e[0])[0] if critical == 0 else (f1 @ e[0])[0]
        return a1, a2, other

    best = None
    for critical in (0, 1):
        cons = [
            {"type": "ineq", "fun": lambda p, c=critical, s=s, k=k: p[2] - s * angles(p, c)[k]}
            for s in (1.0, -1.0)
            for k in (0, 1)
        ]
        cons.append({"type": "ineq", "fun": lambda p, c=critical: angles(p, c)[2] - f_cc})
        a1, a2, _ = angles(z0[:2], critical)
        x0 = np.array([z0[0], z0[1], max(abs(a1), abs(a2))])
        sol = minimize(lambda p: p[2], x0, method="SLSQP", constraints=cons,
                       options={"ftol": 1e-12, "maxiter": 200})
        if sol.success and (best is None or sol.x[2] < best[1]):
            best = (sol.x[:2], sol.x[2])
    return None if best is None else best[0]


def general_shape(shape: SupportShape, f_r, m_r, f_cc, phi_o, dt_orders=None) -> ContactPlan:
    """Solve Eqs. (31)-(34) for every sample; see the module docstring.

    f_r, m_r, f_cc, phi_o are tuples (value, first, second derivative) of arrays.
    Rates come from the implicit-function theorem: J_z z_dot = -(dr/dp) p_dot,
    and z_ddot from differentiating that identity once more (the derivative of
    J along the trajectory is taken by a central difference of the analytic
    Jacobian, step 1e-6 s, O(1e-12) relative error).
    """
    fr, mr, fc, po = f_r[0], m_r[0], f_cc[0], phi_o[0]
    n = len(fc)
    # Initial guess: the circle closed form at the shape's mean radius.
    guess = circle_closed_form(f_r, f_cc)
    z0 = np.column_stack([guess.phi1, guess.phi2, guess.force1, guess.force2])
    z, conv, _ = _newton(shape, z0, fr, mr, fc, po)
    conv &= _eq34_holds(shape, z, fc, po)
    # Continuation along the trajectory from converged neighbours.
    if conv.any() and not conv.all():
        for direction in (1, -1):
            order = range(n) if direction == 1 else range(n - 1, -1, -1)
            last = None
            for i in order:
                if conv[i]:
                    last = i
                    continue
                if last is None:
                    continue
                zi, ci, _ = _newton(shape, z[last:last + 1], fr[i:i + 1], mr[i:i + 1],
                                    fc[i:i + 1], po[i:i + 1])
                if ci[0] and _eq34_holds(shape, zi, fc[i:i + 1], po[i:i + 1])[0]:
                    z[i], conv[i], last = zi[0], True, i
    exact = conv.copy()
    # No root: minimax friction angle, warm-started from the previous sample.
    for i in np.flatnonzero(~exact):
        start = z[i - 1, :2] if i > 0 else z0[i, :2]
        p = _minimax_contacts(shape, start, fr[i], mr[i], fc[i], po[i])
        z[i, :2] = p if p is not None else z0[i, :2]
        z[i, 2:] = np.nan
    # Rates by implicit differentiation where the Jacobian is regular. Where it is
    # singular (a rotationally symmetric shape: Eq. (32) holds for any contacts) and
    # Newton did not move from the circle guess, the guess's exact rates hold.
    rates = np.zeros((n, 4))
    accel = np.zeros((n, 4))
    _, Jz0 = residual_and_jacobian(shape, np.nan_to_num(z), fr, mr, fc, po)
    regular = exact & (np.linalg.cond(Jz0) < 1e10)
    on_guess = exact & ~regular & np.all(np.abs(z - z0) < 1e-12, axis=1)
    rates[on_guess] = np.column_stack([guess.phi1_dot, guess.phi2_dot, np.zeros(n), np.zeros(n)])[on_guess]
    accel[on_guess] = np.column_stack([guess.phi1_ddot, guess.phi2_ddot, np.zeros(n), np.zeros(n)])[on_guess]
    ex = np.flatnonzero(regular)
    if len(ex):
        def jac_p(zz, p):  # d residual / d p for p = (f_r x, f_r y, m_r, f_cc, phi_o), (N, 4, 5)
            Jp = np.zeros((len(zz), 4, 5))
            Jp[:, 0, 0] = Jp[:, 1, 1] = -1.0
            Jp[:, 2, 2] = Jp[:, 3, 3] = -1.0
            h = 1e-7
            r_plus, _ = residual_and_jacobian(shape, zz, p[:, :2], p[:, 2], p[:, 3], p[:, 4] + h)
            r_minus, _ = residual_and_jacobian(shape, zz, p[:, :2], p[:, 2], p[:, 3], p[:, 4] - h)
            Jp[:, :, 4] = (r_plus - r_minus) / (2 * h)
            return Jp

        def pvec(k, idx):
            return np.column_stack([f_r[k][idx], m_r[k][idx], f_cc[k][idx], phi_o[k][idx]])

        def zdot_at(zz, p, pd):
            _, Jz = residual_and_jacobian(shape, zz, p[:, :2], p[:, 2], p[:, 3], p[:, 4])
            rhs = -np.einsum("nij,nj->ni", jac_p(zz, p), pd)
            return np.linalg.solve(Jz, rhs[..., None])[..., 0]

        p0, p1, p2 = pvec(0, ex), pvec(1, ex), pvec(2, ex)
        zd = zdot_at(z[ex], p0, p1)
        # z_ddot = d/dt z_dot along (z_dot, p_dot, p_ddot): central difference in time.
        h = 1e-6
        zdp = zdot_at(z[ex] + h * zd, p0 + h * p1, p1 + h * p2)
        zdm = zdot_at(z[ex] - h * zd, p0 - h * p1, p1 - h * p2)
        rates[ex] = zd
        accel[ex] = (zdp - zdm) / (2 * h)
    phi1, phi2 = _branch(z[:, 0], z[:, 1])
    numeric = ~(regular | on_guess)
    if numeric.any() and dt_orders is not None and n > 2:
        t = dt_orders
        for col, ph in ((0, phi1), (1, phi2)):
            g1 = np.gradient(ph, t, edge_order=2)
            g2 = np.gradient(g1, t, edge_order=2)
            rates[numeric, col] = g1[numeric]
            accel[numeric, col] = g2[numeric]
    return ContactPlan(phi1, phi2, rates[:, 0], rates[:, 1], accel[:, 0], accel[:, 1],
                       z[:, 2], z[:, 3], exact)


def plan_contacts(shape: SupportShape, f_r, m_r, f_cc, phi_o, t) -> ContactPlan:
    """Dispatch: circle with m_r = 0 everywhere -> closed form; otherwise the general solver."""
    if isinstance(shape, Circle) and np.all(np.abs(m_r[0]) <= 1e-12):
        return circle_closed_form(f_r, f_cc)
    return general_shape(shape, f_r, m_r, f_cc, phi_o, dt_orders=t)
