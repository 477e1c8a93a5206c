"""Friction-cone constraints of Eqs. (15)-(16) as solver rows.

For a contact with inward unit normal n and friction coefficient mu, Coulomb's
model requires

    f . n >= 0                                   Eq. (15)
    |f - (f . n) n| <= mu f . n                  Eq. (16)

* 2D: the cone has two edges and (16) is exactly the two linear rows
  +-t . f - mu n . f <= 0 with t the tangent; (15) follows from their sum.
* 3D: (16) is a second-order cone ||T f|| <= mu n . f (T: 2 x 3 tangent basis)
  for conic backends, or the inscribed pyramid with k facets
  m_j . T f <= mu cos(pi / k) n . f,  m_j = (cos(2 pi (j + 1/2) / k), sin(...)),
  for QP-only backends: its vertices lie on the cone, so it is conservative,
  shrinking mu by the factor cos(pi / k) in the directions between vertices.
"""

from __future__ import annotations

import numpy as np


def tangent_basis(n: np.ndarray) -> np.ndarray:
    """Orthonormal tangents of unit normals n (..., d): (..., 1, 2) in 2D, (..., 2, 3) in 3D."""
    if n.shape[-1] == 2:
        return np.stack([-n[..., 1], n[..., 0]], axis=-1)[..., None, :]
    helper = np.where(
        (np.abs(n[..., 0]) < 0.9)[..., None], np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    )
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(n, t1)
    return np.stack([t1, t2], axis=-2)


def pyramid_conservatism(facets: int) -> float:
    """Fraction by which the inscribed k-facet pyramid shrinks mu at worst: 1 - cos(pi / k)."""
    return 1.0 - np.cos(np.pi / facets)


def linear_cone_rows(n: np.ndarray, mu: np.ndarray, facets: int
                     ) -> tuple[np.ndarray, list[str]]:
    """Rows R (..., r, d) with R f <= 0 for the linear cone of each contact, and row names.

    2D: exact two edges, Eq. (16). 3D: inscribed k-facet pyramid.

    Parameters
    ----------
    n : numpy.ndarray
        (..., d) inward unit normals.
    mu : numpy.ndarray
        (...) friction coefficients mu [-].
    facets : int
        Facets k of the 3D pyramid.
    """
    d = n.shape[-1]
    T = tangent_basis(n)
    mu = np.asarray(mu, dtype=float)[..., None, None]
    if d == 2:
        t = T[..., 0, :]
        rows = np.empty(n.shape[:-1] + (2, 2))
        rows[..., 0, :] = t - mu[..., 0] * n  # Eq. (16), both edges
        rows[..., 1, :] = -t - mu[..., 0] * n
        return rows, ["friction edge + (16)", "friction edge - (16)"]
    ang = 2 * np.pi * (np.arange(facets) + 0.5) / facets
    m = np.stack([np.cos(ang), np.sin(ang)], axis=-1)  # (k, 2)
    rows = np.einsum("kj,...jd->...kd", m, T) - mu * np.cos(np.pi / facets) * n[..., None, :]
    return rows, [f"friction facet {j} (16)" for j in range(facets)]
