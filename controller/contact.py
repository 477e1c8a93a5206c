"""Rolling palm contacts and the full-coordinate equations of motion, Eqs. (5)-(6).

Full coordinates ``q = (theta_1 [3], theta_2 [3], x_O, y_O, phi_O)`` [rad, m].
Two holonomic constraints per contact: a convex object of support function
h(psi) (:class:`planner.shapes.SupportShape`) rolling on a flat palm, Sections
2.1-2.3 of Paljug, Yun, Kumar 1992. Palm i touches the body where its outward
normal is ``-n_i``, at body angle ``psi_i = phi_i - phi_O + pi`` (the planner's
convention); write ``chi_i = phi_i - phi_O``. The contact point is

    P_i = r_O + R(phi_O) rho(psi_i) = r_O - h(psi_i) n_i - h'(psi_i) t_i,

(``rho = h u + h' u'``; ``R(phi_O) u(psi_i) = -n_i``), and the constraints are

- contact:  ``C_n,i = n_i . (r_O - E_i) - h(psi_i) = 0``  (palm plane through P_i);
- rolling:  ``C_t,i = t_i . (r_O - E_i) + int_pi^psi_i h - c_i = 0``.

The palm coordinate of the contact, measured from the palm centre, is then
``d_i = t_i . (P_i - E_i) = c_i - (h'(psi_i) + int_pi^psi_i h)``, so
``d_i_dot = -(h + h'')(psi_i) psi_i_dot``: the contact moves along the palm at the
rate it moves along the body's boundary (arc length ``ds = (h + h'') dpsi``,
radius of curvature h + h''), which is rolling without slip: Eq. (2) with
v_rel = 0 (checked in the tests by the velocity of the two material points at the
contact, and by d_i' against (h + h'') psi_i'). For a disc
(h = R) this is ``d_i = R (phi_O - phi_i) + c_i``, Section 2.3.

Equations of motion ``M(q) q_ddot + h(q, q_dot) = B tau + A(q)' lambda`` with
``M = diag(D_1, D_2, D_O)`` (Eqs. (5), (6)) and ``A = dC/dq``. The generalised
constraint force on the object is ``[f_i; (P_i - r_O) x f_i]``, exactly a
force ``f_i = lambda_n,i n_i + lambda_t,i t_i`` through ``P_i``, Eq. (4) (the h' terms of the
normal-angle derivatives cancel because the palm line is tangent at P_i):
``lambda_n,i = f_i . n_i`` is the normal force of Eq. (15) and ``lambda_t,i``
the tangential force of Eq. (16).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from controller.arms import CASADI, inertia_and_bias, palm_frame, unpack
from controller.layout import PARAMS
from planner.shapes import Circle, SupportShape

NQ = 9
NC = 4
NW = 3  # external wrench on the object: w_f (2) [N], w_m [N m]


def split(q):
    return q[0:3], q[3:6], q[6:9]


def shape_key(shape: SupportShape | None):
    """Cache key of the compiled models: None for a disc (its radius is the parameter R)."""
    return None if shape is None or isinstance(shape, Circle) else shape


def object_shape(shape: SupportShape | None, obj) -> SupportShape:
    """The body's support function for the symbolic models.

    A disc takes its radius from the parameter vector (``obj["R"]``, so estimated
    and true radii share one compiled model); any other shape is compiled in.
    """
    return Circle(obj["R"]) if shape_key(shape) is None else shape


def rolling_terms(shape: SupportShape, chi):
    """(h, h', int_pi^psi h) at psi = chi + pi, chi = phi_i - phi_O [m, m, m rad] (SX)."""
    return shape.rolling_terms(chi, CASADI)


def constraints(q, p, c, shape: SupportShape | None = None):
    """Rolling constraints C(q) = 0 (4,), order (C_n1, C_t1, C_n2, C_t2) [m]; see above."""
    a1, a2, obj = unpack(p)
    body = object_shape(shape, obj)
    th1, th2, po = split(q)
    r = po[0:2]
    out = []
    for th, arm, ci in ((th1, a1, c[0]), (th2, a2, c[1])):
        E, n, t, phi = palm_frame(th, arm)
        h, _dh, rolled = rolling_terms(body, phi - po[2])
        out.append(ca.dot(n, r - E) - h)  # palm plane through the contact point
        out.append(ca.dot(t, r - E) + rolled - ci)  # rolling without slip, Eq. (2)
    return ca.vertcat(*out)


def rolling_constants(shape: SupportShape, zeta) -> np.ndarray:
    """c_i (2,) [m] that put each contact at its palm centre (d_i = 0) at pose zeta (5,).

    ``d_i = c_i - h'(psi_i) - int_pi^psi_i h``; for a disc ``c_i = -R (phi_O - phi_i)``.
    """
    z = np.asarray(zeta, dtype=float)
    out = []
    for phi in z[3:5]:
        _h, dh, rolled = shape.rolling_terms(phi - z[2], np)
        out.append(rolled + dh)
    return np.array(out, dtype=float)


_CJAC: dict = {}


def constraint_jacobian(q, p, c, shape: SupportShape | None = None):
    """A(q) = dC/dq (4x9), valid for any SX expression q (via a compiled Function)."""
    key = shape_key(shape)
    if key not in _CJAC:
        qs, ps, cs = ca.SX.sym("q", NQ), ca.SX.sym("p", PARAMS.size), ca.SX.sym("c", 2)
        _CJAC[key] = ca.Function("constraint_jacobian", [qs, ps, cs],
                                 [ca.jacobian(constraints(qs, ps, cs, key), qs)])
    return _CJAC[key](q, p, c)


def mass_and_bias(q, qd, p, w=None):
    """M(q) (9x9) and h(q, q_dot) (9,) of Eqs. (5)-(6) in full coordinates.

    ``w``: the external wrench W on the object besides gravity (w_f [N], w_m [N m] about
    its centre), Eq. (6); None: zero.
    """
    a1, a2, obj = unpack(p)
    th1, th2, _ = split(q)
    D1, b1 = inertia_and_bias(th1, qd[0:3], a1, obj["g"])
    D2, b2 = inertia_and_bias(th2, qd[3:6], a2, obj["g"])
    DO = ca.diag(ca.vertcat(obj["m"], obj["m"], obj["I"]))
    w = ca.DM.zeros(NW) if w is None else w
    bO = ca.vertcat(-obj["m"] * obj["g"][0] - w[0], -obj["m"] * obj["g"][1] - w[1],
                    -w[2])  # b_O - W, Eq. (6) (b_O = 0 in the plane)
    M = ca.diagcat(D1, D2, DO)
    h = ca.vertcat(b1, b2, bO)
    return M, h


def palm_quantities(q, p, c, shape: SupportShape | None = None):
    """Normals n_i, tangents t_i, contact points P_i [m], palm coordinates d_i [m]."""
    a1, a2, obj = unpack(p)
    body = object_shape(shape, obj)
    th1, th2, po = split(q)
    r = po[0:2]
    res = []
    for th, arm in ((th1, a1), (th2, a2)):
        E, n, t, phi = palm_frame(th, arm)
        h, dh, _rolled = rolling_terms(body, phi - po[2])
        res.append((n, t, r - h * n - dh * t, ca.dot(t, r - E) - dh))
    return res


def B_matrix():
    """Torque input map B (9x6): torques act on the six joints only."""
    return ca.vertcat(ca.DM.eye(6), ca.DM.zeros(3, 6))
