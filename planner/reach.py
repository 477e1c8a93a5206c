"""The arms along a plan: joint angles, rates, torques, reach and link clearance.

Given the planned object pose, palm orientations phi_i and contact forces f_i,
each arm's motion follows from the rolling contact (Section 2.3 of Paljug, Yun,
Kumar 1992), and its joint torques from Eq. (5):

* contact point P_i = r_O + R(phi_O) b(psi_i), psi_i = phi_i - phi_O + pi (the body
  normal angle of :mod:`planner.shapes`), with its first two time derivatives;
* palm contact coordinate d_i (arc length along the palm from its centre E_i):
  rolling without slip gives d_i' = -(h + h'')(psi_i) psi_i' (for a disc,
  d_i = R (phi_O - phi_i) + c_i, Section 2.3), with d_i = 0 at the first sample
  (the contacts start at the palm centres, as the simulator does);
* palm centre E_i = P_i - d_i t_i, t_i = (-sin phi_i, cos phi_i), and the joint
  angles by the arm's inverse kinematics (:func:`planner.arms.inverse_kinematics`)
  on its elbow branch; rates from the palm Jacobian,
  J theta' = (E', phi'), J theta'' = (E'', phi'') - J' theta';
* torques tau_i = D_i theta_i'' + b_i + J_P' f_i (Eq. (5), f_i the force of
  palm i on the object) by :func:`planner.arms.inverse_dynamics`.

Checks per sample: the wrist inside its reachable annulus (``reach_margin``),
links 1-2 clear of the object (``link_clearance``; link 3 ends on the palm,
which touches the object by construction), joint and torque limits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.arms import (
    inverse_dynamics,
    inverse_kinematics,
    palm_acceleration_bias,
    palm_jacobian_columns,
)
from planner.shapes import Circle, SupportShape

BOUNDARY_POINTS = 256  # boundary samples for the clearance of a non-circular object
CLEARANCE_BLOCK = 256  # samples per pass of that clearance: its (n, K) temporaries stay in cache


def _cols(v, n: int) -> np.ndarray:
    """Stack a tuple of per-sample components (arrays or numbers) as an (n, len(v)) array."""
    return np.stack([np.broadcast_to(np.asarray(c, dtype=float), (n,)) for c in v], axis=-1)


def _perp(v):
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _rot(v, a):
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def contact_point_rates(shape: SupportShape, pose, phi):
    """P_i, P_i', P_i'' [m, m/s, m/s^2] and d_i, d_i', d_i'' of a palm along the plan.

    ``pose``: (pose, pose', pose'') each (N, 3); ``phi``: (phi_i, phi_i', phi_i'') each (N,).
    """
    po, po_d, po_dd = pose[0][:, 2], pose[1][:, 2], pose[2][:, 2]
    psi = phi[0] - po + np.pi
    psi_d, psi_dd = phi[1] - po_d, phi[2] - po_dd
    h = shape.h_orders(psi, 3)
    rho, rho_psi = h[0] + h[2], h[1] + h[3]  # radius of curvature and its psi-derivative
    e = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    b = shape.boundary(psi)
    b_psi = shape.boundary_dpsi(psi)
    b_psipsi = rho_psi[:, None] * _perp(e) - rho[:, None] * e
    rb, rbp = _rot(b, po), _rot(b_psi, po)
    P = pose[0][:, :2] + rb
    P_d = pose[1][:, :2] + po_d[:, None] * _perp(rb) + rbp * psi_d[:, None]
    P_dd = (pose[2][:, :2] + po_dd[:, None] * _perp(rb) - (po_d**2)[:, None] * rb
            + 2 * (po_d * psi_d)[:, None] * _perp(rbp) + _rot(b_psipsi, po) * (psi_d**2)[:, None]
            + rbp * psi_dd[:, None])
    # rolling: d' = -rho psi'; d = -(S(psi) - S(psi_0)), S = int h dpsi + h'
    if isinstance(shape, Circle):
        d = -shape.radius * (psi - psi[0])
    else:
        from scipy.integrate import cumulative_trapezoid

        d = -(cumulative_trapezoid(h[0], psi, initial=0.0) + h[1] - h[1][0])
    d_d = -rho * psi_d
    d_dd = -(rho_psi * psi_d**2 + rho * psi_dd)
    return (P, P_d, P_dd), (d, d_d, d_dd)


def _det3(u, v, w):
    """Return the determinants of 3 x 3 matrices with columns u, v, w (each three (N,) arrays)."""
    return (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
            + u[2] * (v[0] * w[1] - v[1] * w[0]))


def _segment_distance(p, a, b):
    """Distance from points p (..., 2) to segments ab (..., 2) [m], and the parameter s."""
    ab = b - a
    s = np.clip(np.einsum("...i,...i->...", p - a, ab) / np.maximum(
        np.einsum("...i,...i->...", ab, ab), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[..., None] * ab), axis=-1), s


def disc_clearance(theta, arm, centre, radius):
    """Gap between links 1-2 and a disc (radius [m], centre (N, 2)) [m]; theta (3, N)."""
    from planner.arms import joint_points

    pts = [_cols(p, centre.shape[0]) for p in joint_points(theta, arm)]
    return np.min([_segment_distance(centre, pts[j], pts[j + 1])[0] for j in range(2)],
                  axis=0) - radius


def _clearance_block(shape: SupportShape, psi, centre, po, pts) -> np.ndarray:
    """:func:`link_clearance` of a non-circular shape on a block of n samples (n,) [m].

    The boundary samples are placed in the world frame and measured to each link with
    the arithmetic of :func:`_rot` and :func:`_segment_distance`, element by element on
    x and y apart ((n, K) arrays, no (n, K, 2) stacks); the square root is taken after
    the minimum over K (sqrt is monotone and correctly rounded: the same number).
    """
    vx, vy = shape.boundary(psi).T
    hs = shape.h(psi)
    c, s_ = np.cos(po)[:, None], np.sin(po)[:, None]
    bx = centre[:, :1] + (c * vx - s_ * vy)
    by = centre[:, 1:] + (s_ * vx + c * vy)
    out = np.full(len(po), np.inf)
    for j in range(2):
        a, ab = pts[j], pts[j + 1] - pts[j]
        ax, ay, abx, aby = a[:, :1], a[:, 1:], ab[:, :1], ab[:, 1:]
        t = np.clip(((bx - ax) * abx + (by - ay) * aby)
                    / np.maximum(abx * abx + aby * aby, 1e-300), 0.0, 1.0)
        ex, ey = bx - (ax + t * abx), by - (ay + t * aby)
        gap = np.sqrt((ex * ex + ey * ey).min(axis=1))  # the nearest boundary sample
        _, s = _segment_distance(centre, pts[j], pts[j + 1])
        near = pts[j] + s[:, None] * (pts[j + 1] - pts[j]) - centre
        body = _rot(near, -po)  # in the body frame
        depth = (hs - body @ np.stack([np.cos(psi), np.sin(psi)])).min(axis=1)
        out = np.minimum(out, np.where(depth > 0, -depth, gap))
    return out


def link_clearance(shape: SupportShape, theta, arm, pose):
    """Smallest gap between links 1-2 of an arm and the object (N,) [m]; negative: overlap.

    A disc in closed form. Another convex shape through ``BOUNDARY_POINTS`` boundary
    directions: the gap is the distance of the nearest boundary sample to the link; an
    overlap is minus the depth, inside the shape, of the link's point nearest the
    centre, min over psi of h(psi) - p.u(psi) (the distance of an inner point p to the
    boundary of a convex shape with support function h), as a disc's is r - |p|. In
    blocks of ``CLEARANCE_BLOCK`` samples (each sample's gap is its own).
    """
    centre, po = pose[:, :2], pose[:, 2]
    if isinstance(shape, Circle):
        return disc_clearance(theta, arm, centre, shape.radius)
    from planner.arms import joint_points

    pts = [_cols(p, len(po)) for p in joint_points(theta, arm)]
    psi = np.linspace(0.0, 2 * np.pi, BOUNDARY_POINTS, endpoint=False)
    out = np.empty(len(po))
    for lo in range(0, len(po), CLEARANCE_BLOCK):
        block = slice(lo, lo + CLEARANCE_BLOCK)
        out[block] = _clearance_block(shape, psi, centre[block], po[block],
                                      [p[block] for p in pts])
    return out


@dataclass
class ArmMotion:
    """One arm along the plan: joint angles (N, 3) with rates, torques, margins."""

    theta: np.ndarray  # [rad]
    theta_dot: np.ndarray  # [rad/s]
    theta_ddot: np.ndarray  # [rad/s^2]
    tau: np.ndarray  # [N m]
    reach_margin: np.ndarray  # (N,) [m]
    link_clearance: np.ndarray  # (N,) [m]


def arm_motion(shape: SupportShape, arm, elbow: int, gravity, pose, phi, force) -> ArmMotion:
    """Joint motion and torques of one arm that realise the planned palm motion and force.

    ``arm``: :class:`planner.arms.ArmParams`; ``pose``: pose derivatives 0..2 (N, 3);
    ``phi``: (phi_i, phi_i', phi_i'') (N,); ``force``: f_i, palm on object (N, 2) [N].
    At samples out of reach the wrist is taken to the nearest reachable point (so the
    columns stay finite) and ``reach_margin`` is negative.
    """
    a = arm.as_dict()
    (P, P_d, P_dd), (d, d_d, d_dd) = contact_point_rates(shape, pose, phi)
    ph, ph_d, ph_dd = phi
    n = np.stack([np.cos(ph), np.sin(ph)], axis=-1)
    t = _perp(n)
    t_d = -ph_d[:, None] * n
    t_dd = -ph_dd[:, None] * n - (ph_d**2)[:, None] * t
    E = P - d[:, None] * t
    E_d = P_d - d_d[:, None] * t - d[:, None] * t_d
    E_dd = P_dd - d_dd[:, None] * t - 2 * d_d[:, None] * t_d - d[:, None] * t_dd

    l1, l2, l3 = arm.lengths
    wrist = E - l3 * n - np.asarray(arm.base)
    dist = np.linalg.norm(wrist, axis=1)
    margin = np.minimum(l1 + l2 - dist, dist - abs(l1 - l2))
    # out of reach: the nearest reachable wrist, so that theta stays finite (flagged)
    lo, hi = abs(l1 - l2) + 1e-9, l1 + l2 - 1e-9
    scale = np.clip(dist, lo, hi) / np.maximum(dist, 1e-300)
    E_ik = np.asarray(arm.base) + wrist * scale[:, None] + l3 * n
    th, _ = inverse_kinematics((E_ik[:, 0], E_ik[:, 1]), ph, a, elbow)
    theta = np.stack(th, axis=0)  # (3, N)
    theta = np.unwrap(theta, axis=1)

    cols = [tuple(np.broadcast_to(np.asarray(c, dtype=float), ph.shape) for c in col)
            for col in palm_jacobian_columns(theta, a)]  # J's columns, each (J_x, J_y, 1)
    # det J = l1 l2 sin(theta_2): singular only with the elbow straight (edge of reach),
    # where the least-squares rates are taken
    det = _det3(*cols)
    singular = np.abs(det) < 1e-9
    safe_det = np.where(singular, 1.0, det)

    def solve(rhs):
        """J x = rhs by Cramer's rule on the columns (batched LAPACK is slow on 3 x 3)."""
        r = (rhs[:, 0], rhs[:, 1], rhs[:, 2])
        out = np.column_stack([_det3(*(r if j == k else cols[j] for j in range(3))) / safe_det
                               for k in range(3)])
        if singular.any():
            J = np.stack([np.column_stack(c)[singular] for c in cols], axis=-1)
            out[singular] = np.einsum("nij,nj->ni", np.linalg.pinv(J, rcond=1e-12),
                                      rhs[singular])
        return out

    theta_d = solve(np.column_stack([E_d, ph_d]))
    bias = _cols(palm_acceleration_bias(theta, theta_d.T, a), len(ph))
    theta_dd = solve(np.column_stack([E_dd, ph_dd]) - bias)
    tau = _cols(inverse_dynamics(theta, theta_d.T, theta_dd.T, a, gravity,
                                 force=(force[:, 0], force[:, 1]),
                                 point=(P[:, 0], P[:, 1])), len(ph))  # Eq. (5)
    clear = link_clearance(shape, theta, a, pose[0])
    return ArmMotion(theta.T.copy(), theta_d, theta_dd, tau, margin, clear)


def arm_checks(motions, robots, t):
    """Per-sample arm status codes and the first violation of each arm.

    Returns
    -------
    status : numpy.ndarray
        (N,) array of '' or one of unreachable / collision / joint_limit /
        torque_limit (the first that applies, in that order, over both arms).
    first : tuple or None
        (sample, arm index, constraint, violation, message) of the earliest
        violation (violation in m, rad or N m), or None.
    """
    n = len(t)
    status = np.full(n, "", dtype="<U16")
    found = []
    for k, (m, arm) in enumerate(zip(motions, (robots.arm1, robots.arm2))):
        checks: list[tuple[str, np.ndarray, str, Callable[..., str]]] = [("unreachable", -m.reach_margin, "reach",
                   lambda i, v, k=k: f"arm {k + 1} out of reach at t = {t[i]:.4g} s (sample {i}): "
                                     f"its wrist is {v:.4g} m beyond the reachable annulus")]
        checks.append(("collision", -m.link_clearance, "link clearance",
                       lambda i, v, k=k: f"arm {k + 1} hits the object at t = {t[i]:.4g} s "
                                         f"(sample {i}): links 1-2 overlap it by {v:.4g} m"))
        if arm.joint_limits is not None:
            lim = np.asarray(arm.joint_limits)
            over = np.maximum(lim[:, 0] - m.theta, m.theta - lim[:, 1])  # (N, 3)
            j = np.argmax(over, axis=1)
            checks.append(("joint_limit", over[np.arange(n), j], "joint limit",
                           lambda i, v, k=k, j=j: f"arm {k + 1} joint {j[i] + 1} leaves its "
                           f"limits by {v:.4g} rad at t = {t[i]:.4g} s (sample {i})"))
        if arm.torque_limits is not None:
            over = np.abs(m.tau) - np.asarray(arm.torque_limits)
            j = np.argmax(over, axis=1)
            checks.append(("torque_limit", over[np.arange(n), j], "torque limit",
                           lambda i, v, k=k, j=j, m=m: f"arm {k + 1} joint {j[i] + 1} needs "
                           f"{m.tau[i, j[i]]:.4g} N m, {v:.4g} N m over its limit, at "
                           f"t = {t[i]:.4g} s (sample {i})"))
        for code, violation, name, msg in checks:
            bad = violation > 0
            status = np.where((status == "") & bad, code, status)
            if bad.any():
                i = int(np.argmax(bad))
                found.append((i, k, f"arm {k + 1} {name}", float(violation[i]), msg(i, violation[i])))
    first = min(found, key=lambda f: f[0]) if found else None
    return status, first
