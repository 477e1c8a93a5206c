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


def test_cvxpy_ecos_solves_this_kilonewton_allocation():
    """Unscaled, cvxpy's ECOS said infeasible_inaccurate on this feasible 3D 4-contact
    allocation (load 1.2 kN: the epigraph of |f|^2 / 2 reaches 1e6); it solves in load units."""
    case = random_case(100042, True)
    got, status = verdict(case, "cvxpy:ECOS")
    assert (got, status) == (True, "optimal")


@pytest.mark.parametrize("seed", [150009, 150125])
def test_highs_reports_these_infeasible_allocations_infeasible(seed):
    """HiGHS proves both infeasible (its model status kInfeasible); through qpsolvers only
    "not found" came back, and the phase-one problem that stood in for the status failed
    (150009) or made HiGHS's QP solver cycle without end (150125)."""
    got, status = verdict(random_case(seed, False), "qpsolvers:highs")
    assert (got, status) == (False, "infeasible")


def test_highs_always_gets_a_time_and_iteration_limit():
    from planner.backends.qpsolvers_ import SETTINGS
    from planner.models import BackendOptions

    s = SETTINGS["highs"].build(1e-9, BackendOptions(), "qpsolvers")
    assert s["time_limit"] > 0 and s["qp_iteration_limit"] > 0
    s = SETTINGS["highs"].build(1e-9, BackendOptions(time_limit_s=0.5, max_iterations=7),
                                "qpsolvers")
    assert s["time_limit"] == 0.5 and s["qp_iteration_limit"] == 7


def test_highs_iteration_limit_is_a_status():
    """A HiGHS solve stopped by its QP iteration limit reports max_iterations, not a hang."""
    from planner.models import BackendOptions

    case = next(c for c in CASES if c.feasible and c.contacts >= 4)
    sol = get_backend("qpsolvers:highs").solve(case.problem("pyramid"),
                                               BackendOptions(max_iterations=1))
    assert sol.status[0] == "max_iterations"


def test_max_margin_balance_on_ecos_matches_clarabel_to_1e9():
    """max_margin on a 4-contact 3D grasp (mu 0.8, 1 N <= f_n <= 20 N): ECOS, in load units
    with its tolerances in newtons, meets balance below 1e-9 N like Clarabel, and the same
    smallest margin to 1e-6 rad."""
    import numpy as np

    import planner

    rng = np.random.default_rng(1)
    ang = 2 * np.pi * np.arange(4) / 4 + rng.uniform(-0.3, 0.3, 4)
    elev = rng.uniform(-0.4, 0.4, 4)
    d = np.stack([np.cos(ang) * np.cos(elev), np.sin(ang) * np.cos(elev), np.sin(elev)], axis=1)
    f, m = rng.normal(size=3) * 2.0, rng.normal(size=3) * 0.04
    runs = {b: planner.allocate(0.1 * d, -d, 0.8, f, m, backend=b, objective="max_margin",
                                max_normal_force=20.0, min_normal_force=1.0)
            for b in ("cvxpy:CLARABEL", "cvxpy:ECOS")}
    for name, res in runs.items():
        assert res.status.value == "optimal", name
        assert res.balance_residual < 1e-9, (name, res.balance_residual)
    assert abs(runs["cvxpy:ECOS"].min_margin - runs["cvxpy:CLARABEL"].min_margin) < 1e-6
