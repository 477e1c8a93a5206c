"""Rolling palm contacts and the full-coordinate equations of motion, Eqs. (5)-(6).

Full coordinates ``q = (theta_1 [3], theta_2 [3], x_O, y_O, phi_O)`` [rad, m].
Two holonomic constraints per contact (a disc rolling on a flat palm,
Section 2.3 of Paljug, Yun, Kumar 1992):

- contact:  ``C_n,i = n_i . (r_O - E_i) - R = 0``  (the ball touches palm i);
- rolling:  ``C_t,i = t_i . (r_O - E_i) - R (phi_O - phi_i) - c_i = 0``, i.e.
  ``d_i = R (phi_O - phi_i) + c_i`` with ``d_i = t_i . (r_O - E_i)`` the
  contact coordinate along the palm, measured from the palm centre [m].

The sign: in the palm's frame the disc rolls on a fixed line with angular
velocity ``phi_O_dot - phi_i_dot``; with ``t_i`` the normal turned by +90 deg,
no slip needs ``d_i_dot = R (phi_O_dot - phi_i_dot)`` (checked in the tests by
the velocity of the two material points at the contact).

Equations of motion ``M(q) q_ddot + h(q, q_dot) = B tau + A(q)' lambda`` with
``M = diag(D_1, D_2, D_O)`` (Eqs. (5), (6)) and ``A = dC/dq``. The generalised
constraint force on the object is ``[f_i; -R lambda_t,i]``, which is exactly a
force ``f_i = lambda_n,i n_i + lambda_t,i t_i`` through ``P_i = r_O - R n_i``:
``lambda_n,i = f_i . n_i`` is the normal force of Eq. (15) and ``lambda_t,i``
the tangential force of Eq. (16).
"""

from __future__ import annotations

import casadi as ca

from controller.arms import inertia_and_bias, palm_frame, unpack
from controller.layout import PARAMS

NQ = 9
NC = 4
NW = 3  # external wrench on the object: w_f (2) [N], w_m [N m]


def split(q):
    return q[0:3], q[3:6], q[6:9]


def constraints(q, p, c):
    """Rolling constraints C(q) = 0 (4,), order (C_n1, C_t1, C_n2, C_t2) [m]."""
    a1, a2, obj = unpack(p)
    th1, th2, po = split(q)
    r = po[0:2]
    out = []
    for th, arm, ci in ((th1, a1, c[0]), (th2, a2, c[1])):
        E, n, t, phi = palm_frame(th, arm)
        out.append(ca.dot(n, r - E) - obj["R"])
        out.append(ca.dot(t, r - E) - obj["R"] * (po[2] - phi) - ci)
    return ca.vertcat(*out)


_CJAC = None


def constraint_jacobian(q, p, c):
    """A(q) = dC/dq (4x9), valid for any SX expression q (via a compiled Function)."""
    global _CJAC
    if _CJAC is None:
        qs, ps, cs = ca.SX.sym("q", NQ), ca.SX.sym("p", PARAMS.size), ca.SX.sym("c", 2)
        _CJAC = ca.Function("constraint_jacobian", [qs, ps, cs],
                            [ca.jacobian(constraints(qs, ps, cs), qs)])
    return _CJAC(q, p, c)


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


def palm_quantities(q, p, c):
    """Normals n_i, tangents t_i, contact points P_i, contact coordinates d_i."""
    a1, a2, obj = unpack(p)
    th1, th2, po = split(q)
    r = po[0:2]
    res = []
    for th, arm in ((th1, a1), (th2, a2)):
        E, n, t, _phi = palm_frame(th, arm)
        res.append((n, t, r - obj["R"] * n, ca.dot(t, r - E)))
    return res


def B_matrix():
    """Torque input map B (9x6): torques act on the six joints only."""
    return ca.vertcat(ca.DM.eye(6), ca.DM.zeros(3, 6))
