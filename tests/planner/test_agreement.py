"""No false verdicts: every backend agrees with the verdict known by construction.

A seeded subset (20 feasible + 20 infeasible) of bench/bench_agreement.py's 400-problem
sweep, 2D and 3D, 2-8 contacts; each problem's feasibility is certified by construction
(forces strictly inside the cones, or a separating half-space), not by a solver.
"""

import pytest

from bench.bench_agreement import cases, random_case, verdict
from planner.backends import available_backends, get_backend

CASES = cases(20, 20, seed=7)


@pytest.mark.parametrize("name", available_backends())
def test_every_backend_agrees_on_the_seeded_subset(name):
    be = get_backend(name)
    wrong = []
    for case in CASES:
        if be.supports(case.dim, case.contacts) is not None:
            continue
        got, status = verdict(case, name)
        if got is not case.feasible:
            wrong.append((case.seed, case.feasible, status))
    assert not wrong, wrong


def test_the_subset_holds_both_kinds_in_2d_and_3d():
    kinds = {(c.dim, c.feasible) for c in CASES}
    assert kinds == {(2, True), (2, False), (3, True), (3, False)}
    assert {c.contacts for c in CASES} >= {2, 3, 4, 5}


@pytest.mark.parametrize("seed", [100138, 200087, 300043])
def test_proxqp_no_longer_calls_these_feasible_allocations_infeasible(seed):
    """ProxQP's default eps_primal_inf = 1e-4 declared these (7-contact, 3D, loads up to
    1.8 kN) infeasible after 7-15 iterations; with it at 1e-6 they solve."""
    case = random_case(seed, True)
    got, status = verdict(case, "qpsolvers:proxqp")
    assert got is True, status
    ref, _ = verdict(case, "cvxpy:CLARABEL")
    assert ref is True
