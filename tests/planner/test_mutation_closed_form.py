"""The closed-form backend (planner/backends/closed_form.py) on small batches, quietly.

Written against the mutants of `make mutate` that survived: any chunk size gives the same
answers (a pass of one sample is allowed), a batch mixing feasible, infeasible and
nearly coincident contacts raises no floating-point warning, and the balance of
Eqs. (29)-(30) holds to round-off even where A A' is ill-conditioned.
"""

import warnings

import numpy as np
import pytest

from planner.backends.closed_form import ClosedForm
from planner.force_problem import build_problem, residuals


def _batch():
    pts = np.array([[[-0.1, 0.0], [0.1, 0.0]], [[-0.1, 0.0], [0.1, 0.0]],
                    [[-1e-5, 0.0], [1e-5, 1e-6]], [[-0.1, 0.0], [0.1, 0.0]]])
    nrm = np.array([[[1.0, 0.2], [-1.0, 0.3]], [[0.0, 1.0], [0.0, 1.0]],
                    [[1.0, 0.0], [-1.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]]])
    force = np.array([[0.0, 2.0], [0.0, -2.0], [0.0, 1.0], [0.0, 0.0]])
    moment = np.array([[0.01], [0.0], [0.0], [0.0]])
    return build_problem(pts, nrm, np.full(2, 0.6), force, moment,
                         critical_force=np.array([1.0, 1.0, 3.0, 0.0]))


def test_closed_form_is_quiet_chunk_free_and_balanced():
    problem = _batch()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sol = ClosedForm().solve(problem)
        one = ClosedForm(chunk_size=1).solve(problem)
    np.testing.assert_array_equal(one.x, sol.x)
    assert one.status.tolist() == sol.status.tolist()
    assert sol.status[1] == "infeasible" and sol.status[0] == "optimal"
    ok = sol.status == "optimal"
    bal, viol = residuals(problem, np.nan_to_num(sol.x))
    assert ok[2] and bal[2] < 1e-12 and viol[ok].max() < 1e-9
    with pytest.raises(ValueError, match="chunk_size must be positive or None, got 0"):
        ClosedForm(chunk_size=0)
