"""Plane-geometry helpers for the contact planner: perpendiculars, cross products, angles."""

from __future__ import annotations

import numpy as np


def perp(v: np.ndarray) -> np.ndarray:
    """Rotate 2D vectors (..., 2) by +90 degrees."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return the scalar cross product a_x b_y - a_y b_x of 2D vectors (..., 2)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def unit(angle: np.ndarray) -> np.ndarray:
    """Return the unit vectors (cos angle, sin angle), shape (..., 2)."""
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def rotate(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate 2D vectors (..., 2) counter-clockwise by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def angle_with_rates(v, v_dot, v_ddot):
    """Theta = atan2(v), theta_dot, theta_ddot for 2D vector signals (N, 2)."""
    r2 = np.einsum("ij,ij->i", v, v)
    c1 = cross2(v, v_dot)
    theta = np.arctan2(v[:, 1], v[:, 0])
    theta_dot = c1 / r2
    theta_ddot = cross2(v, v_ddot) / r2 - 2.0 * c1 * np.einsum("ij,ij->i", v, v_dot) / r2**2
    return theta, theta_dot, theta_ddot
