"""Every native status of every installed solver maps to one of ours, the same way on every path.

The native statuses are enumerated from the solver packages where they expose
them (``clarabel.SolverStatus``, ``osqp.SolverStatus``, ``piqp.Status``,
``proxsuite.proxqp.QPSolverOutput``, the ``scs`` constants, cvxpy's
``cvxpy.settings``); ECOS exports none, so its exit flags are ECOS's documented
list, and a real ECOS solve checks one of them.
"""

from __future__ import annotations

import warnings

import clarabel
import cvxpy.settings as cps
import ecos
import highspy
import numpy as np
import osqp
import piqp
import pytest
import scipy.sparse as sp
import scs
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL as CvxpyClarabel
from proxsuite import proxqp

from planner.backends import (
    available_backends,
    clarabel_,
    cvxpy_,
    ecos_,
    get_backend,
    osqp_,
    qpsolvers_,
    scs_,
)
from planner.backends.base import SolverSettings
from planner.errors import SolverError
from planner.models import BackendOptions
from planner.status import Status


def _members(enum) -> list[str]:
    return [name for name in enum.__members__]


def test_status_lists_are_read_from_the_packages():
    """The enumerations below are the packages' own, not copies of our tables."""
    assert "NumericalError" in dir(clarabel.SolverStatus) and len(_members(osqp.SolverStatus)) >= 10
    assert {"PIQP_SOLVED", "PIQP_NUMERICS"} <= set(_members(piqp.Status))
    assert "PROXQP_SOLVED" in _members(proxqp.QPSolverOutput)


NATIVE = {
    "clarabel": (clarabel_.STATUS_MAP,
                 [s for s in dir(clarabel.SolverStatus) if not s.startswith("_")]),
    "osqp": (osqp_.STATUS_MAP, _members(osqp.SolverStatus)),
    "piqp": (qpsolvers_.PIQP_STATUS_MAP, _members(piqp.Status)),
    "proxqp": (qpsolvers_.PROXQP_STATUS_MAP, _members(proxqp.QPSolverOutput)),
    "scs": (scs_.STATUS_MAP, [n for n in dir(scs) if n.isupper() and isinstance(getattr(scs, n), int)]),
    "ecos": (ecos_.STATUS_MAP, [0, 1, 2, 10, 11, 12, -1, -2, -3, -4, -7]),  # include/ecos.h
    "cvxpy": (cvxpy_.STATUS_MAP, cps.SOLUTION_PRESENT + cps.INF_OR_UNB + cps.ERROR),
    "highs": (qpsolvers_.HIGHS_STATUS_MAP, _members(highspy.HighsModelStatus)),
}


@pytest.mark.parametrize("solver", sorted(NATIVE))
def test_every_native_status_has_exactly_one_entry(solver):
    table, natives = NATIVE[solver]
    assert natives, solver
    assert set(natives) == set(table), (solver, set(natives) ^ set(table))
    for native in natives:
        assert isinstance(table[native], Status)


@pytest.mark.parametrize("solver", sorted(NATIVE))
def test_only_a_solved_status_is_optimal_and_infeasibility_is_primal(solver):
    """Inaccurate is never optimal; dual infeasibility is never reported as infeasible."""
    table, _ = NATIVE[solver]
    for native, ours in table.items():
        word = str(native).lower()
        if ours is Status.optimal:
            assert "inacc" not in word and "almost" not in word and native not in (10,), native
        if "dual" in word or native in (2, 12) and solver == "ecos":
            assert not ours.is_infeasible, native


def _through_cvxpy(clarabel_status: str) -> Status:
    """cvxpy's own Clarabel table, then ours: the status the cvxpy backend reports."""
    return cvxpy_.STATUS_MAP[CvxpyClarabel.STATUS_MAP.get(clarabel_status, cps.SOLVER_ERROR)]


@pytest.mark.parametrize("name", [s for s in dir(clarabel.SolverStatus) if not s.startswith("_")])
def test_clarabel_status_is_the_same_through_every_interface(name):
    """batched:clarabel, qpsolvers:clarabel and cvxpy:CLARABEL agree on each Clarabel status.

    cvxpy folds Unsolved and CallbackTerminated into its solver_error, so through cvxpy they
    read numerical_error, and MaxTime into user_limit (its one status for every limit), so it
    reads max_iterations; every other status is the same on all three paths.
    """
    native = getattr(clarabel.SolverStatus, name)
    batched = clarabel_.status_of(native)
    via_qpsolvers = qpsolvers_.native_status("clarabel", {"status": native})
    assert batched is via_qpsolvers
    if name in ("Unsolved", "CallbackTerminated"):
        assert _through_cvxpy(name) is Status.numerical_error
    elif name == "MaxTime":
        assert _through_cvxpy(name) is Status.max_iterations
    else:
        assert _through_cvxpy(name) is batched, name


def test_clarabel_numerical_error_is_numerical_error_everywhere():
    native = clarabel.SolverStatus.NumericalError
    assert clarabel_.status_of(native) is Status.numerical_error
    assert qpsolvers_.native_status("clarabel", {"status": native}) is Status.numerical_error
    assert _through_cvxpy("NumericalError") is Status.numerical_error


@pytest.mark.parametrize("member", _members(osqp.SolverStatus))
def test_osqp_status_is_the_same_through_qpsolvers_and_batched(member):
    class Info:
        status_val = int(osqp.SolverStatus[member])

    assert osqp_.status_of(Info) is qpsolvers_.native_status("osqp", {"info": Info})
    assert osqp_.status_of(Info) is osqp_.STATUS_MAP[member]


@pytest.mark.parametrize("name", scs_.STATUS_MAP)
def test_scs_status_val_maps_by_its_documented_constant(name):
    assert qpsolvers_.native_status("scs", {"status_val": getattr(scs, name)}) is scs_.STATUS_MAP[name]


def test_an_undocumented_status_is_an_error_not_a_guess():
    with pytest.raises(SolverError, match="undocumented status"):
        clarabel_.status_of("SomethingNew")
    with pytest.raises(SolverError, match="undocumented status"):
        ecos_.status_of({"exitFlag": 99})


def test_a_real_ecos_solve_reports_a_documented_exit_flag():
    """min x s.t. x <= -1, x >= 0: primal infeasible, ECOS_PINF."""
    G = sp.csc_matrix(np.array([[1.0], [-1.0]]))
    res = ecos.solve(np.array([1.0]), G, np.array([-1.0, 0.0]), {"l": 2, "q": []}, verbose=False)
    assert ecos_.status_of(res["info"]) is Status.infeasible


def test_a_real_osqp_solve_reports_primal_infeasibility():
    solver = osqp.OSQP()
    A = sp.csc_matrix(np.array([[1.0], [1.0]]))
    solver.setup(sp.identity(1, format="csc"), np.zeros(1), A, np.array([1.0, -np.inf]),
                 np.array([np.inf, -1.0]), **osqp_.SETTINGS.build(1e-9, BackendOptions(), "native"))
    assert osqp_.status_of(solver.solve().info) is Status.infeasible


# ----------------------------------------------------------------------------- settings

TABLES: dict[str, SolverSettings] = {
    "clarabel": clarabel_.SETTINGS, "osqp": osqp_.SETTINGS, "scs": scs_.SETTINGS,
    "ecos": ecos_.SETTINGS, **qpsolvers_.SETTINGS,
}


def test_each_solver_has_one_settings_table_shared_by_its_interfaces():
    for solver in ("clarabel", "osqp", "scs", "ecos"):
        assert qpsolvers_.SETTINGS[solver] is TABLES[solver]
        assert cvxpy_.SOLVERS[solver.upper()][3] is TABLES[solver]


def test_osqp_gets_polishing_not_the_deprecated_polish():
    for interface in ("cvxpy", "qpsolvers", "native"):
        s = osqp_.SETTINGS.build(1e-9, BackendOptions(), interface)
        assert s["polishing"] is True and "polish" not in s


@pytest.mark.parametrize("name", ["batched:osqp", "qpsolvers:osqp", "cvxpy:OSQP"])
def test_osqp_backends_raise_no_deprecation_warning(name):
    from planner.force_problem import build_problem

    prob = build_problem(np.array([[[-0.1, 0.0], [0.1, 0.0]]]), np.array([[[1.0, 0], [-1.0, 0]]]),
                         np.array([0.5, 0.5]), np.array([[0.0, 4.2]]), np.zeros((1, 1)),
                         critical_force=np.array([5.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        sol = get_backend(name).solve(prob)
    assert sol.status[0] == "optimal"


def test_settings_follow_the_options():
    opts = BackendOptions(tolerance=1e-7, max_iterations=17, time_limit_s=2.5)
    s = clarabel_.SETTINGS.build(1e-7, opts, "native")
    assert s["tol_gap_abs"] == s["tol_gap_rel"] == s["tol_feas"] == 1e-7
    assert s["max_iter"] == 17 and s["time_limit"] == 2.5 and s["verbose"] is False
    assert ecos_.SETTINGS.build(1e-14, BackendOptions(), "qpsolvers")["abstol"] == ecos_.FLOOR
    assert scs_.SETTINGS.build(1e-9, opts, "qpsolvers")["time_limit_secs"] == 2.5


def test_every_registered_solver_has_a_settings_table_or_needs_none():
    for name in available_backends():
        family, _, solver = name.partition(":")
        if family == "qpsolvers" and solver not in ("daqp", "quadprog"):
            assert solver in qpsolvers_.SETTINGS, name
