"""The cvxpy backends' thin path gives what the old per-call path gives, sample by sample.

``CvxpyBackend(solver)`` keeps its parameterised problem per structure and checks
accuracy once per batch (planner/backends/cvxpy_.py); the reference is
``thin=False``, a new problem per call and each sample checked as it is solved.
Same x to 1e-9 N, same statuses, on the paper's allocation (warm start on and off,
solved twice so the second call reuses the kept problem) and on seeded feasible and
infeasible problems of bench/bench_agreement.py with exact cones (2D edges, 3D
second-order cones, Eq. (16)), ECOS in units of the load.
"""

import numpy as np
import pytest

from bench.bench_agreement import cases
from planner.backends.cvxpy_ import SOLVERS, CvxpyBackend
from planner.models import BackendOptions, PlanRequest
from planner.planning import prepare
from planner.status import Status

INSTALLED = sorted(SOLVERS)


def _same(a, b):
    assert list(a.status) == list(b.status)
    assert list(a.iterations) == list(b.iterations)  # the same solves, warm or cold alike
    assert np.array_equal(np.isnan(a.x), np.isnan(b.x))
    ok = ~np.isnan(a.x)
    assert np.abs(a.x[ok] - b.x[ok]).max(initial=0.0) <= 1e-9


@pytest.mark.parametrize("solver", INSTALLED)
def test_thin_cvxpy_matches_the_old_path_on_the_paper_allocation(short_request, solver):
    problem = prepare(PlanRequest.model_validate(short_request)).problem.subset(slice(0, 8))
    thin, old = CvxpyBackend(solver), CvxpyBackend(solver, thin=False)
    for warm in (True, False) if thin.capabilities.warm_start else (False,):
        options = BackendOptions(warm_start=warm)
        ref = old.solve(problem, options)
        first, again = thin.solve(problem, options), thin.solve(problem, options)
        _same(first, ref)
        _same(again, ref)  # the kept problem, first sample cold again
        assert set(first.status) == {Status.optimal.value}
    # the answer balances the load (Eqs. (29)-(30)) and keeps inside the cones
    bal = np.einsum("smn,sn->sm", problem.A, first.x) - problem.b
    viol = np.einsum("spn,sn->sp", problem.G, first.x) - problem.h
    scale = 1.0 + np.abs(problem.b).max()
    assert np.abs(bal).max() <= 1e-8 * scale and viol.max() <= 1e-8 * scale


@pytest.mark.parametrize("solver", INSTALLED)
def test_thin_cvxpy_matches_the_old_path_on_feasible_and_infeasible_problems(solver):
    thin, old = CvxpyBackend(solver), CvxpyBackend(solver, thin=False)
    verdicts = set()
    for case in cases(3, 3, seed=5):
        problem = case.problem("exact" if (case.dim == 2 or thin.capabilities.socp) else "pyramid")
        sol = thin.solve(problem)
        _same(sol, old.solve(problem))
        verdicts.add((case.feasible, sol.status[0]))
    assert (True, Status.optimal.value) in verdicts
    assert {(False, Status.infeasible.value), (False, Status.infeasible_inaccurate.value)} & verdicts


def test_thin_cvxpy_keeps_one_problem_per_structure(short_request):
    problem = prepare(PlanRequest.model_validate(short_request)).problem.subset(slice(0, 3))
    be = CvxpyBackend("CLARABEL")
    a = be.solve(problem)
    kept = next(iter(be._local.problems.values()))[0]
    b = be.solve(problem.subset(slice(1, 3)))
    assert next(iter(be._local.problems.values()))[0] is kept  # reused, not rebuilt
    np.testing.assert_allclose(b.x, a.x[1:], rtol=0, atol=1e-9)
    other = cases(1, 0, seed=2)[0].problem("exact")  # another structure: its own problem
    assert be.solve(other).status[0] == Status.optimal.value
    assert len(be._local.problems) == 2
