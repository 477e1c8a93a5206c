"""Mutation round 5: the planner functions rewritten for speed (docs/mutation.md, round 5).

Written against the survivors of mutmut on ``SupportShape.h_orders`` /
``boundary_and_dpsi``, ``Ellipse.h`` / ``h_orders`` (the support function h(psi) and its
derivatives of Eqs. (29)-(34)), ``reach.link_clearance`` in blocks of ``CLEARANCE_BLOCK``
samples with ``_segment_distance``, and ``contact_general.residual_and_jacobian(...,
jacobian=...)`` with the line search of ``_newton`` (whose survivors are all equivalent:
no test here). Each test checks a property of the geometry, not the code's own
arithmetic: the boundary and its tangent against the ellipse's equation and finite
differences, the clearance against brute-force distances.
"""

import numpy as np
import pytest

from planner import arms, reach
from planner.shapes import Circle, Ellipse

A, B = 0.10, 0.06
ELLIPSE = Ellipse(A, B)


def test_boundary_tangent_keeps_the_shape_of_psi_and_is_the_derivative_of_the_boundary():
    """b(psi) and db/dpsi for psi of any shape (..., 2), as documented: on a (3, 24) grid
    and at a scalar, db/dpsi is the central difference of b, the point lies on
    x^2/a^2 + y^2/b^2 = 1, and the one-pass boundary_and_dpsi gives the same numbers."""
    grid = np.linspace(-3.5, 3.5, 72).reshape(3, 24)
    step = 1e-6
    for psi in (grid, np.float64(0.7)):
        b, db = ELLIPSE.boundary(psi), ELLIPSE.boundary_dpsi(psi)
        assert b.shape == db.shape == np.shape(psi) + (2,)
        np.testing.assert_allclose((b[..., 0] / A) ** 2 + (b[..., 1] / B) ** 2, 1.0, rtol=1e-14)
        fd = (ELLIPSE.boundary(psi + step) - ELLIPSE.boundary(psi - step)) / (2 * step)
        np.testing.assert_allclose(db, fd, atol=1e-9)
        both = ELLIPSE.boundary_and_dpsi(psi)
        np.testing.assert_array_equal(both[0], b)
        np.testing.assert_array_equal(both[1], db)


def _world_boundary(centre, po, k):
    """k boundary points of ELLIPSE at each pose, world frame: x, y each (n, k) [m]."""
    psi = np.linspace(0.0, 2 * np.pi, k, endpoint=False)
    b = ELLIPSE.boundary(psi)
    c, s = np.cos(po)[:, None], np.sin(po)[:, None]
    return (centre[:, :1] + c * b[:, 0] - s * b[:, 1],
            centre[:, 1:] + s * b[:, 0] + c * b[:, 1])


def _to_segment(px, py, a, b):
    """Distance from points (px, py) (n, k) to the segments a-b (n, 2), and the parameter."""
    ab = b - a
    t = np.clip(((px - a[:, :1]) * ab[:, :1] + (py - a[:, 1:]) * ab[:, 1:])
                / (ab**2).sum(axis=1)[:, None], 0.0, 1.0)
    return np.hypot(px - a[:, :1] - t * ab[:, :1], py - a[:, 1:] - t * ab[:, 1:]), t


def test_ellipse_link_clearance_in_blocks_against_brute_force_distances():
    """520 random arm poses and ellipse poses around links 1-2 (two full blocks of
    CLEARANCE_BLOCK and a partial third; many beyond the ends of a link). Clear: the
    gap is the least distance of the BOUNDARY_POINTS boundary samples to the two
    segments, by hand. Overlapping: minus the distance of the link point nearest the
    centre (inside the ellipse by its equation) to a dense boundary."""
    rng = np.random.default_rng(5)
    n = 2 * reach.CLEARANCE_BLOCK + 8  # two full blocks and a partial third
    arm = arms.robot1().as_dict()
    theta = np.vstack([rng.uniform(-1.5, 1.5, n), rng.uniform(-2.0, 2.0, n),
                       rng.uniform(-1.0, 1.0, n)])
    pts = [reach._cols(p, n) for p in arms.joint_points(theta, arm)]
    beta, r = rng.uniform(0.0, 2 * np.pi, n), rng.uniform(0.0, 0.5, n)
    centre = pts[1] * rng.uniform(0.0, 1.0, n)[:, None] + r[:, None] * np.column_stack(
        [np.cos(beta), np.sin(beta)])
    po = rng.uniform(-np.pi, np.pi, n)
    got = reach.link_clearance(ELLIPSE, theta, arm, np.column_stack([centre, po]))

    bx, by = _world_boundary(centre, po, reach.BOUNDARY_POINTS)
    gaps = [_to_segment(bx, by, pts[j], pts[j + 1]) for j in range(2)]
    gap = np.min([g.min(axis=1) for g, _ in gaps], axis=0)
    clear = got > 0
    assert 150 < clear.sum() < n - 30
    np.testing.assert_allclose(got[clear], gap[clear], rtol=1e-13, atol=1e-16)
    # the helper on (n, K, 2) points, as its docstring allows: the same distances
    far, _ = reach._segment_distance(np.stack([bx, by], axis=-1), pts[0][:, None], pts[1][:, None])
    np.testing.assert_allclose(far, gaps[0][0], rtol=1e-13, atol=1e-16)
    # the nearest boundary sample lies beyond an end of the link (t clipped) in many samples
    nearest_t = np.choose(np.argmin([g.min(axis=1) for g, _ in gaps], axis=0),
                          [t[np.arange(n), g.argmin(axis=1)] for g, t in gaps])
    assert ((nearest_t == 0.0) & clear).sum() > 20

    o = np.flatnonzero(~clear)  # overlapping samples only (the dense boundary is costly)
    dx, dy = _world_boundary(centre[o], po[o], 2048)
    depth = np.full(len(o), -np.inf)
    c, s = np.cos(po[o]), np.sin(po[o])
    for j in range(2):
        a, b = pts[j][o], pts[j + 1][o]
        _, t = _to_segment(centre[o, :1], centre[o, 1:], a, b)
        near = a + t * (b - a)
        q = near - centre[o]
        inside = ((c * q[:, 0] + s * q[:, 1]) / A) ** 2 + ((c * q[:, 1] - s * q[:, 0]) / B) ** 2 < 1
        d = np.hypot(dx - near[:, :1], dy - near[:, 1:]).min(axis=1)
        depth = np.maximum(depth, np.where(inside, d, -np.inf))
    assert np.isfinite(depth).all()
    np.testing.assert_allclose(got[o], -depth, atol=3e-5)


@pytest.mark.parametrize("order", [-1, 4])
def test_h_orders_refuses_an_order_h_refuses(order):
    """h and h_orders agree on the orders they accept: 0..3, for the disc and the ellipse."""
    for shape in (Circle(0.11), Ellipse(0.11, 0.07)):
        with pytest.raises(ValueError, match=f"order must be 0..3, got {order}"):
            shape.h_orders(np.array([0.3]), order)
