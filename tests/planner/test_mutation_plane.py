"""planner/plane.py on stacks of any depth (the helpers promise (..., 2) arrays)."""

import numpy as np

from planner import plane


def test_plane_helpers_on_a_stack_of_stacks():
    v = np.arange(12.0).reshape(2, 3, 2) - 5.0
    w = v[::-1, ::-1] + 0.5
    p = plane.perp(v)
    assert p.shape == (2, 3, 2)
    np.testing.assert_array_equal(p[..., 0], -v[..., 1])
    np.testing.assert_array_equal(p[..., 1], v[..., 0])
    np.testing.assert_allclose(plane.cross2(v, w), v[..., 0] * w[..., 1] - v[..., 1] * w[..., 0])
    a = np.linspace(-1.0, 2.0, 6).reshape(2, 3)
    np.testing.assert_allclose(plane.rotate(v, a), plane.rotate(v.reshape(-1, 2), a.ravel()).reshape(2, 3, 2))
    np.testing.assert_allclose(plane.rotate(plane.unit(a), -a), np.tile([1.0, 0.0], (2, 3, 1)), atol=1e-15)
