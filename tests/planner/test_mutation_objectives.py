"""The weighted objective (planner/objectives.py) against an independent cvxpy model.

Written against the mutants that survived `make mutate`: the weighted answer where a
friction cone binds (the scaled inequality rows matter), and the internal-force target
per sample of a batch.
"""

import cvxpy as cp
import numpy as np
import pytest

from planner import objectives
from planner.backends import get_backend
from planner.force_problem import build_problem
from planner.models import Objective


def _direct(problem, i, w, f0):
    """minimise 1/2 sum_k w_k |f_k - f0_k|^2 s.t. A f = b, G f <= h, SOC, written out."""
    n = problem.n
    f = cp.Variable(n)
    W = np.repeat(w, problem.dim)
    cons = [problem.A[i] @ f == problem.b[i], problem.G[i] @ f <= problem.h[i]]
    cons += [cp.norm(problem.C[i, q] @ f) <= problem.c[i, q] @ f for q in range(problem.C.shape[1])]
    cp.Problem(cp.Minimize(0.5 * cp.sum(cp.multiply(W, cp.square(f - f0.reshape(-1))))),
               cons).solve(solver=cp.CLARABEL)
    return f.value


@pytest.mark.parametrize("dim", [2, 3])
def test_weighted_with_a_binding_cone_matches_a_direct_model(dim):
    if dim == 2:
        pts = np.array([[-0.1, 0.0], [0.1, 0.0]])
        nrm = np.array([[1.0, 0.0], [-1.0, 0.0]])
        force, moment = np.array([0.0, 3.0]), np.array([0.0])
        f0 = np.array([[2.0, 4.0], [-1.0, 3.0]])  # far outside the cones (mu = 0.4)
    else:
        pts = np.array([[-0.1, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, -0.1, 0.0]])
        nrm = -pts / 0.1
        force, moment = np.array([0.0, 0.5, 3.0]), np.array([0.0, 0.0, 0.1])
        f0 = np.array([[1.0, 0.0, 4.0], [-1.0, 1.0, 2.0], [0.0, 1.0, -1.0]])
    l = len(pts)
    w = np.array([1.0, 4.0, 0.25][:l])
    problem = build_problem(pts[None], nrm[None], np.full(l, 0.4), force[None], moment[None],
                            min_normal_force=1.0)  # h != 0: not invariant under scaling
    sol = objectives.solve(get_backend("cvxpy:CLARABEL"), problem,
                           Objective(kind="weighted", weights=w.tolist(), target_forces=f0.tolist()))
    x = _direct(problem, 0, w, f0)
    np.testing.assert_allclose(sol.x[0], x, atol=1e-4)  # interior-point accuracy
    assert sol.status[0] == "optimal" and sol.extras["objective"] == "weighted"
    margins = objectives.friction_margins(problem, sol.x)
    assert margins.min() < 1e-6  # a cone binds: the scaled inequality rows are exercised


def test_internal_force_target_is_per_sample_of_a_batch():
    """f^0 = (f_I/2 e12, -f_I/2 e12) with each sample's own e12 (Eq. (18))."""
    pts = np.array([[[-0.1, 0.0], [0.1, 0.0]], [[0.0, -0.3], [0.0, 0.1]]])
    nrm = np.array([[[1.0, 0.0], [-1.0, 0.0]], [[0.0, 1.0], [0.0, -1.0]]])
    problem = build_problem(pts, nrm, np.full(2, 0.8), np.array([[0.0, 1.0], [1.0, 0.0]]),
                            np.zeros((2, 1)))
    target = objectives._target(problem, Objective(kind="weighted", internal_force=6.0))
    np.testing.assert_allclose(target, [[3.0, 0.0, -3.0, 0.0], [0.0, 3.0, 0.0, -3.0]])
    three = build_problem(np.zeros((1, 3, 2)) + np.arange(3)[None, :, None] * [1.0, 0.5],
                          np.tile([0.0, 1.0], (1, 3, 1)), np.full(3, 0.5), np.array([[0.0, 1.0]]),
                          np.zeros((1, 1)))
    with pytest.raises(objectives.ProblemError, match="exactly two contacts"):
        objectives._target(three, Objective(kind="weighted", internal_force=6.0))
    assert objectives._target(three, Objective(kind="weighted")).shape == (1, 6)
    assert not objectives._target(three, Objective(kind="weighted")).any()
