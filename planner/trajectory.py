"""Desired object trajectories and their time derivatives.

The planner needs the pose p_O = (x_O, y_O, phi_O) and its derivatives up to
the fourth: the resultant of Eqs. (29)-(30) uses the acceleration, and the
palm-orientation rates phi_i_dot and phi_i_ddot (which the 1992 planner did
not give, Section 5.1) need its third and fourth derivatives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.models import SampledTrajectory, SinusoidTrajectory

ORDERS = 5  # derivatives 0..4


@dataclass(frozen=True)
class Samples:
    """Sampled signal with derivatives: ``d[k]`` is the k-th derivative, shape (N, ...)."""

    t: np.ndarray
    d: tuple[np.ndarray, ...]


def _bc(end_condition: str, trailing: tuple):
    if end_condition == "not-a-knot":
        return None
    zero = np.zeros(trailing)
    orders = (3, 4) if end_condition == "natural" else (1, 2)  # at-rest: v = a = 0
    cond = [(k, zero) for k in orders]
    return (cond, cond)


def spline_derivatives(t: np.ndarray, y: np.ndarray, end_condition: str, orders: int) -> tuple:
    """Quintic interpolating B-spline of y(t) (axis 0) and its derivatives 0..orders-1."""
    y = np.asarray(y, dtype=float)
    from scipy.interpolate import make_interp_spline  # only sampled paths need it

    spl = make_interp_spline(t, y, k=5, bc_type=_bc(end_condition, y.shape[1:]), axis=0)
    return tuple(spl(t, nu=k) if k else np.asarray(y, dtype=float) for k in range(orders))


def sinusoid(traj: SinusoidTrajectory) -> Samples:
    """Eq. (35): x = x_init + A [sin(w t - pi/2) + 1] = x_init + A (1 - cos w t), w = 2 pi / T_m."""
    n = traj.sample_count()
    t = np.arange(n) / traj.rate
    w = 2.0 * np.pi / traj.period
    c, s = np.cos(w * t), np.sin(w * t)
    x = [
        traj.x_init + traj.amplitude * (np.sin(w * t - np.pi / 2) + 1.0),  # Eq. (35)
        traj.amplitude * w * s,
        traj.amplitude * w**2 * c,
        -traj.amplitude * w**3 * s,
        -traj.amplitude * w**4 * c,
    ]
    d = []
    for k in range(ORDERS):
        pose = np.zeros((n, 3))
        pose[:, 0] = x[k]
        if k == 0:
            pose[:, 1] = traj.y
            pose[:, 2] = traj.phi
        d.append(pose)
    return Samples(t, tuple(d))


def sampled(traj: SampledTrajectory) -> Samples:
    """Differentiate explicit pose samples through their quintic interpolant.

    Parameters
    ----------
    traj : SampledTrajectory
        Times t [s] and x_O [m], y_O [m], phi_O [rad] at each, with the interpolant's
        ``end_condition``.

    Returns
    -------
    Samples
        ``d[k]`` (N, 3), the k-th time derivative of the pose at the sample times,
        k = 0..4 [m/s^k, rad/s^k].
    """
    t = np.asarray(traj.t, dtype=float)
    pose = np.column_stack([traj.x, traj.y, traj.phi]).astype(float)
    return Samples(t, spline_derivatives(t, pose, traj.end_condition, ORDERS))


def pose_samples(traj) -> Samples:
    """Sample the desired object pose and its derivatives 0-4, for either trajectory kind.

    Parameters
    ----------
    traj : SinusoidTrajectory or SampledTrajectory
        Eq. (35) (:func:`sinusoid`) or explicit samples (:func:`sampled`).

    Returns
    -------
    Samples
        Sample times t [s] and ``d[k]`` (N, 3), the k-th derivative of (x_O, y_O, phi_O)
        [m/s^k, rad/s^k].
    """
    return sinusoid(traj) if isinstance(traj, SinusoidTrajectory) else sampled(traj)


def per_sample(value, t: np.ndarray, width: int | None, end_condition: str, orders: int = 3):
    """Expand a constant or per-sample input into its derivatives 0..orders-1 at ``t``.

    Parameters
    ----------
    value : float or array_like
        One value (a number, or ``width`` components) held constant, or one per sample,
        (N,) or (N, width); in the input's unit (f_cc^d [N], wrench [N, N, N m]).
    t : numpy.ndarray
        Sample times (N,) [s].
    width : int or None
        Components per sample, or None for a scalar input.
    end_condition : str
        End condition of the quintic interpolant of per-sample values (as for
        :class:`~planner.models.SampledTrajectory`).
    orders : int
        How many derivatives to return, the value itself included.

    Returns
    -------
    tuple of numpy.ndarray
        Derivatives 0..orders-1, each (N,) or (N, width) [unit / s^k]; a constant's
        derivatives are zero.
    """
    arr = np.asarray(value, dtype=float)
    n = len(t)
    shape = (n,) if width is None else (n, width)
    if arr.ndim == (0 if width is None else 1):
        return (np.broadcast_to(arr, shape).copy(),) + tuple(np.zeros(shape) for _ in range(orders - 1))
    return spline_derivatives(t, arr, end_condition, orders)
