"""The thin per-sample paths give what the generic qpsolvers path gives, sample by sample.

``qpsolvers:daqp`` calls ``daqp.solve`` itself, ``qpsolvers:osqp`` keeps one OSQP
workspace updated per sample, quadprog, ProxQP, PIQP and Clarabel go through their own
APIs (ProxQP and PIQP set up once and updated; planner/backends/qpsolvers_.py, THIN);
the reference is the same backend with ``thin=False``, every sample through
``qpsolvers.solve_problem``. Same x to 1e-9 N, same statuses, on the paper's
allocation and on the seeded feasible and infeasible problems of
bench/bench_agreement.py (2D and 3D pyramids, 2-8 contacts, phase-one verdicts).
"""

import numpy as np
import pytest

from bench.bench_agreement import cases
from planner.backends.qpsolvers_ import THIN, WARM, QpsolversBackend
from planner.models import BackendOptions, PlanRequest
from planner.planning import prepare
from planner.status import Status


def _same(problem, solver, options=None):
    thin, generic = QpsolversBackend(solver), QpsolversBackend(solver, thin=False)
    a, b = thin.solve(problem, options), generic.solve(problem, options)
    assert list(a.status) == list(b.status)
    assert np.array_equal(np.isnan(a.x), np.isnan(b.x))
    ok = ~np.isnan(a.x)
    assert np.abs(a.x[ok] - b.x[ok]).max(initial=0.0) <= 1e-9
    return a


# warm start on and off; off only where the solver takes one (WARM)
@pytest.mark.parametrize(("solver", "warm"), [(s, True) for s in sorted(THIN)]
                         + [(s, False) for s in sorted(THIN & WARM)])
def test_thin_path_matches_qpsolvers_on_the_paper_allocation(short_request, solver, warm):
    req = PlanRequest.model_validate(short_request)
    problem = prepare(req).problem.subset(slice(0, 20))
    sol = _same(problem, solver, BackendOptions(warm_start=warm))
    assert set(sol.status) == {Status.optimal.value}
    # the answer balances the load (Eqs. (29)-(30)) and keeps inside the cones
    bal = np.einsum("smn,sn->sm", problem.A, sol.x) - problem.b
    viol = np.einsum("spn,sn->sp", problem.G, sol.x) - problem.h
    assert np.abs(bal).max() <= 1e-8 and viol.max() <= 1e-8


@pytest.mark.parametrize("solver", sorted(THIN))
def test_thin_path_matches_qpsolvers_on_feasible_and_infeasible_problems(solver):
    verdicts = set()
    for case in cases(6, 6, seed=11):
        problem = case.problem("pyramid")
        sol = _same(problem, solver)
        verdicts.add((case.feasible, sol.status[0]))
    # both kinds were met, and the infeasible ones were diagnosed, not just "failed"
    assert (True, Status.optimal.value) in verdicts
    assert (False, Status.infeasible.value) in verdicts


@pytest.mark.parametrize("solver", sorted(THIN))
def test_thin_path_takes_an_empty_batch(short_request, solver):
    problem = prepare(PlanRequest.model_validate(short_request)).problem.subset(slice(0, 0))
    sol = QpsolversBackend(solver).solve(problem)
    assert sol.x.shape == (0, problem.n) and sol.status.shape == (0,)

