"""planner/kernels.py: a singular 3 x 3 stack gives non-finite answers quietly.

The callers detect the non-finite rows themselves (a degenerate sample), so solve3 must not
also warn: a batch with one singular sample would otherwise spam every plan.
"""

import warnings

import numpy as np

from planner.kernels import solve3


def test_solve3_of_singular_samples_is_quietly_non_finite():
    M = np.stack([np.eye(3) * 2.0, np.zeros((3, 3)),
                  np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]])])
    b = np.array([[2.0, 4.0, 6.0], [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 0/0 (sample 1), a nonzero adjugate over 0 (sample 2)
        x = solve3(M, b)
    np.testing.assert_allclose(x[0], [1.0, 2.0, 3.0])
    assert not np.isfinite(x[1]).any() and not np.isfinite(x[2]).any()
