"""Small dense kernels on stacks of 3 x 3 (and up to 6 x 6) matrices.

Written out entry by entry: for the tiny matrices of force allocation they
beat batched LAPACK calls by a wide margin (bench/bench_planner.py), and they
vectorise over the N samples of a trajectory.
"""

from __future__ import annotations

import numpy as np


def det3(M: np.ndarray) -> np.ndarray:
    """Return the determinants of a stack of 3 x 3 matrices (..., 3, 3), by the triple product."""
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
    d, e, f = M[..., 1, 0], M[..., 1, 1], M[..., 1, 2]
    g, h, i = M[..., 2, 0], M[..., 2, 1], M[..., 2, 2]
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def gram(A: np.ndarray) -> np.ndarray:
    """Return A A^T for a stack of small matrices (N, m, n), entry by entry.

    Faster than a batched matmul for m, n <= 6.
    """
    m = A.shape[1]
    G = np.empty((A.shape[0], m, m))
    for i in range(m):
        for j in range(i, m):
            G[:, i, j] = G[:, j, i] = np.einsum("nk,nk->n", A[:, i], A[:, j])
    return G


def solve3(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a stack of 3 x 3 systems M x = b by the adjugate, shapes (N, 3, 3), (N, 3).

    A singular matrix gives non-finite entries, which the callers detect.
    """
    a, b_, c = M[:, 0, 0], M[:, 0, 1], M[:, 0, 2]
    d, e, f = M[:, 1, 0], M[:, 1, 1], M[:, 1, 2]
    g, h, i = M[:, 2, 0], M[:, 2, 1], M[:, 2, 2]
    A_, B_, C_ = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A_ + b_ * B_ + c * C_
    with np.errstate(divide="ignore", invalid="ignore"):  # singular: non-finite, caught later
        inv = np.stack([
            np.stack([A_, c * h - b_ * i, b_ * f - c * e], axis=1),
            np.stack([B_, a * i - c * g, c * d - a * f], axis=1),
            np.stack([C_, b_ * g - a * h, a * e - b_ * d], axis=1),
        ], axis=1) / det[:, None, None]
        return np.einsum("nij,nj->ni", inv, b)


def cross_matrix(r: np.ndarray) -> np.ndarray:
    """Rows mapping a force to its moment r x f: (..., 1, 2) in 2D, (..., 3, 3) in 3D.

    Parameters
    ----------
    r : numpy.ndarray
        Lever arms (..., d) [m], d = 2 or 3.
    """
    if r.shape[-1] == 2:
        return np.stack([-r[..., 1], r[..., 0]], axis=-1)[..., None, :]
    z = np.zeros(r.shape[:-1])
    return np.stack(
        [
            np.stack([z, -r[..., 2], r[..., 1]], axis=-1),
            np.stack([r[..., 2], z, -r[..., 0]], axis=-1),
            np.stack([-r[..., 1], r[..., 0], z], axis=-1),
        ],
        axis=-2,
    )
