"""The plan as the controller's reference, interpolated to the control instants.

The plan carries, per sample, the object pose with its first three
derivatives and the palm orientations with their first two. Between samples
each derivative order k is the cubic Hermite interpolant of that order's
samples with the plan's order k + 1 as its slopes
(``scipy.interpolate.CubicHermiteSpline``), and the highest order the plan
gives is a cubic interpolating spline (``make_interp_spline``, whose
derivative is the one order more the controller needs). So a plan sampled at
100 Hz drives a 1 kHz controller without the staircase of a sample-and-hold,
every order passes through the plan's own samples, and the orders agree with
each other to O(h^4). (``BPoly.from_derivatives`` would match all orders in
one polynomial but builds it interval by interval in Python: 4 s for the
paper's 8001 samples.) ``f_cc^d`` and a per-sample external wrench go through a
cubic interpolating spline, which also gives their rates.

Past the plan's end the reference holds its last sample, at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline, make_interp_spline

from planner import grasp


def _hermite(t, derivs, at, orders):
    """Derivative orders 0..orders-1 of a signal whose orders derivs[k] (N, m) are sampled.

    Order k < len(derivs) - 1: cubic Hermite of derivs[k] with slopes derivs[k + 1];
    the last given order and the one above it: a cubic spline of the last order.
    """
    out = [CubicHermiteSpline(t, derivs[k], derivs[k + 1], axis=0)(at)
           for k in range(len(derivs) - 1)]
    last = make_interp_spline(t, derivs[-1], k=min(3, len(t) - 1), axis=0)
    out += [last(at), last(at, nu=1)]
    return out[:orders]


def _spline(t, y, at, orders=2):
    y = np.asarray(y, dtype=float)
    if np.all(y == y[:1]):  # constant: exact, rates zero
        return [np.broadcast_to(y[:1], (len(at),) + y.shape[1:]).copy()] + [
            np.zeros((len(at),) + y.shape[1:]) for _ in range(orders - 1)]
    spl = make_interp_spline(t, y, k=min(3, len(t) - 1), axis=0)
    return [spl(at, nu=k) for k in range(orders)]


@dataclass
class ReferenceTable:
    """The reference at every control instant (row k at ``t[k]``)."""

    t: np.ndarray  # (K,) [s]
    zeta: np.ndarray  # (K, 5) (x_O, y_O, phi_O, phi_1, phi_2) [m, rad]
    zeta_dot: np.ndarray
    zeta_ddot: np.ndarray
    zeta_dddot: np.ndarray
    f_cc_d: np.ndarray  # (K,) [N]
    f_cc_d_dot: np.ndarray  # [N/s]
    wrench: np.ndarray  # (K, 3) external wrench W [N, N, N m]
    wrench_dot: np.ndarray
    tau1: np.ndarray  # (K, 3) planned joint torques [N m]
    tau2: np.ndarray


def reference_table(plan: dict, times: np.ndarray) -> ReferenceTable:
    """Interpolate the plan's columns (:func:`controller.plan_source.plan_arrays`) to ``times``."""
    t = plan["t"]
    at = np.clip(times, t[0], t[-1])
    past = times > t[-1]
    pose = _hermite(t, [plan["pose"], plan["pose_dot"], plan["pose_ddot"], plan["pose_dddot"]],
                    at, 4)
    phi = _hermite(t, [np.column_stack([plan["phi1"], plan["phi2"]]),
                       np.column_stack([plan["phi1_dot"], plan["phi2_dot"]]),
                       np.column_stack([plan["phi1_ddot"], plan["phi2_ddot"]])], at, 4)
    z = [np.column_stack([pose[k], phi[k]]) for k in range(4)]
    for k in (1, 2, 3):  # at rest past the end
        z[k][past] = 0.0
    fcc, fcc_dot = _spline(t, plan["f_cc_desired"], at)
    w, w_dot = _spline(t, plan.get("external_wrench", np.zeros((len(t), 3))), at)
    fcc_dot[past], w_dot[past] = 0.0, 0.0
    taus = [_spline(t, plan.get(k, np.zeros((len(t), 3))), at, 1)[0] for k in ("tau1", "tau2")]
    return ReferenceTable(times, *z, fcc, fcc_dot, w, w_dot, *taus)


def disc_e12(phi1, phi2, phi1_dot=0.0, phi2_dot=0.0):
    """e12 and its rate for a disc held by palms at phi_1, phi_2 [rad], rates [rad/s].

    The contacts are P_i = r_O - R n_i (:func:`planner.grasp.e12` and
    :func:`planner.grasp.e12_rate` of them; R and r_O cancel, so unit R is used).
    """
    n1 = np.array([np.cos(phi1), np.sin(phi1)])
    n2 = np.array([np.cos(phi2), np.sin(phi2)])
    n1_dot = phi1_dot * np.array([-n1[1], n1[0]])
    n2_dot = phi2_dot * np.array([-n2[1], n2[0]])
    return grasp.e12(-n1, -n2), grasp.e12_rate(-n1, -n2, -n1_dot, -n2_dot)
