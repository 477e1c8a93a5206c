"""Every installed backend against the closed form (planar) and against each other (3D)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planner
from planner.allocation import build_problem
from planner.backends import available_backends, get_backend
from planner.errors import ProblemError, SolverNotFound
from planner.friction_cone import pyramid_conservatism

BACKENDS = available_backends()
SOC = [b for b in BACKENDS if get_backend(b).capabilities.socp]
QP_ONLY = [b for b in BACKENDS if not get_backend(b).capabilities.socp and b != "closed-form"]

# Per-backend force tolerances [N] in 3D: ECOS stalls at 1e-8 ("close to optimal") and
# SCS is first order; both land within ~1e-4 N on second-order cones, qpsolvers' ECOS
# (a QP recast as an SOCP) within ~1e-4 N on pyramids. Everything else meets 1e-6 N.
TOL_3D = {"cvxpy:ECOS": 1e-4, "cvxpy:SCS": 1e-4, "qpsolvers:ecos": 3e-4, "qpsolvers:scs": 1e-4}
# ECOS reports "close to optimal" where a cone binds: inaccurate, never optimal.
MAY_BE_INACCURATE = {"cvxpy:ECOS", "qpsolvers:ecos"}


def test_at_least_eight_backends_are_installed():
    assert len(BACKENDS) >= 8, BACKENDS
    assert {"closed-form", "cvxpy:CLARABEL", "batched:osqp", "batched:clarabel"} <= set(BACKENDS)


@pytest.mark.parametrize("name", BACKENDS)
def test_planar_plan_agrees_with_closed_form_to_1e6(short_request, name):
    ref = planner.plan(short_request, backend="closed-form")
    got = planner.plan(short_request, backend=name)
    assert got.status.value == "optimal", got.solver.statuses
    for col in ("f1", "f2"):
        assert np.abs(got.array(col) - ref.array(col)).max() <= 1e-6
    assert got.solver.max_balance_residual <= 1e-6
    assert got.solver.max_cone_violation <= 1e-6
    assert np.abs(got.array("f_cc") - 10.0).max() <= 1e-6


def _planar_problem(mu, fcc, tilt, load=(0.0, 4.2)):
    """Two contacts on a unit-radius disc, normals tilted up by `tilt` [rad] (a V cradle)."""
    tilt = np.atleast_1d(tilt)
    N = len(tilt)
    n1 = np.stack([np.cos(tilt), np.sin(tilt)], axis=1)
    n2 = np.stack([-np.cos(tilt), np.sin(tilt)], axis=1)
    points = np.stack([-0.1 * n1, -0.1 * n2], axis=1)
    normals = np.stack([n1, n2], axis=1)
    return build_problem(points, normals, np.broadcast_to(mu, (N, 2)),
                         np.broadcast_to(load, (N, 2)), np.zeros((N, 1)),
                         critical_force=np.full(N, fcc))


@pytest.mark.parametrize("name", BACKENDS)
def test_binding_cone_raises_the_critical_force_identically(name):
    """Small mu: the cones need more squeeze than f_cc^d; every backend finds the same lambda."""
    prob = _planar_problem(mu=0.1, fcc=1.0, tilt=np.array([0.0, 0.05, -0.05]))
    ref = get_backend("closed-form").solve(prob)
    sol = get_backend(name).solve(prob)
    allowed = {"optimal", "inaccurate"} if name in MAY_BE_INACCURATE else {"optimal"}
    assert set(sol.status) <= allowed, sol.status
    assert np.abs(sol.x - ref.x).max() <= (1e-5 if name in MAY_BE_INACCURATE else 1e-6)
    f1 = ref.x[:, :2]
    assert np.all(f1[:, 0] > 1.0 + 1e-3)  # f_cc raised above f_cc^d = 1 N


@pytest.mark.parametrize("name", BACKENDS)
def test_infeasible_cradle_is_infeasible_on_every_backend(name):
    """Normals 60 deg up, mu = 0.1: e12 is outside both cones (Eq. (17) fails), f_cc^d = 10 N unreachable."""
    prob = _planar_problem(mu=0.1, fcc=10.0, tilt=np.array([np.pi / 3]))
    sol = get_backend(name).solve(prob)
    assert sol.infeasible().all(), sol.status
    assert np.all(np.isnan(sol.x))


def test_infeasible_allocation_has_a_diagnosis():
    req = {
        "contacts": [
            {"point": [-0.05, -0.0866], "normal": [0.5, 0.866], "friction_coefficient": 0.1},
            {"point": [0.05, -0.0866], "normal": [-0.5, 0.866], "friction_coefficient": 0.1},
        ],
        "force": [0.0, 4.2], "moment": 0.0, "critical_force": 10.0,
    }
    res = planner.allocate(req)
    assert res.status.value == "infeasible"
    d = res.diagnosis
    assert d is not None and d.contact in (0, 1)
    assert "friction" in d.constraint or "critical" in d.constraint
    assert d.violation > 0.1
    assert np.all(np.isfinite(res.forces))


@pytest.mark.parametrize("name", ["batched:osqp", "batched:clarabel"])
def test_batched_backends_isolate_infeasible_samples(name):
    tilt = np.array([0.0, np.pi / 3, 0.1, np.pi / 3, 0.0, 0.2, np.pi / 3, 0.0])
    prob = _planar_problem(mu=0.1, fcc=10.0, tilt=tilt)
    ref = get_backend("closed-form").solve(prob)
    sol = get_backend(name).solve(prob)
    np.testing.assert_array_equal(sol.infeasible(), ref.infeasible())
    ok = ~ref.infeasible()
    assert np.abs(sol.x[ok] - ref.x[ok]).max() <= 1e-6


# ----------------------------------------------------------------------------- 3D


def _grasp3d(rng, l=3, mu=0.8, load_scale=2.0):
    """l contacts on a sphere of radius 0.1, around its equator, pushing inward."""
    ang = 2 * np.pi * np.arange(l) / l + rng.uniform(-0.3, 0.3, l)
    elev = rng.uniform(-0.4, 0.4, l)
    dirs = np.stack([np.cos(ang) * np.cos(elev), np.sin(ang) * np.cos(elev), np.sin(elev)], axis=1)
    contacts = [{"point": (0.1 * d).tolist(), "normal": (-d).tolist(), "friction_coefficient": mu}
                for d in dirs]
    return {
        "contacts": contacts,
        "force": (rng.normal(size=3) * load_scale).tolist(),
        "moment": (rng.normal(size=3) * 0.02 * load_scale).tolist(),
        "min_normal_force": 1.0,
    }


@pytest.mark.parametrize("seed", range(4))
def test_3d_conic_backends_agree(seed):
    """Exact second-order cones. Where cones bind, an interior-point answer at gap 1e-9 is
    good to about 1e-5 N (the error goes as the square root of the gap), so the reference
    is Clarabel at 1e-11 and the default-tolerance backends must land within 5e-5 N."""
    req = _grasp3d(np.random.default_rng(seed), l=3 + seed % 2)
    results = {b: planner.allocate(req, backend=b) for b in SOC}
    ref = planner.allocate({**req, "backend_options": {"tolerance": 1e-11}}, backend="cvxpy:CLARABEL")
    assert ref.status.value == "optimal"
    for name, res in results.items():
        assert res.status.value == "optimal", name
        tol = max(TOL_3D.get(name, 1e-6), 5e-5)
        assert np.abs(np.array(res.forces) - np.array(ref.forces)).max() <= tol, name
        assert res.balance_residual <= 1e-6 and res.cone_violation <= 1e-6


@pytest.mark.parametrize("seed", range(4))
def test_3d_pyramid_backends_agree_and_are_conservative(seed):
    req = _grasp3d(np.random.default_rng(seed), l=3 + seed % 2)
    results = {b: planner.allocate(req, backend=b) for b in QP_ONLY}
    ref = results["qpsolvers:quadprog"]  # quadprog is a dependency: its absence fails here
    soc = planner.allocate(req, backend="cvxpy:CLARABEL")
    mu_eff = 0.8 * (1 - pyramid_conservatism(8))
    for name, res in results.items():
        assert res.status.value in ({"optimal", "inaccurate"} if name in MAY_BE_INACCURATE
                                    else {"optimal"}), name
        assert np.abs(np.array(res.forces) - np.array(ref.forces)).max() <= TOL_3D.get(name, 1e-6), name
        # the inscribed pyramid lies inside the exact cone
        assert np.all(np.tan(res.friction_angles) <= 0.8 + 1e-6)
    # where the exact cone does not bind, pyramid and cone give the same forces
    if max(np.tan(soc.friction_angles)) < mu_eff - 1e-3:
        assert np.abs(np.array(ref.forces) - np.array(soc.forces)).max() <= 1e-6


@pytest.mark.parametrize("name", [b for b in BACKENDS if b != "closed-form"])
def test_3d_infeasible_on_every_backend(name):
    """Three palms under a sphere (all normals up) cannot pull it down: Eq. (15)."""
    req = {
        "contacts": [
            {"point": [0.03, 0, -0.095], "normal": [-0.3, 0, 1], "friction_coefficient": 0.3},
            {"point": [-0.015, 0.026, -0.095], "normal": [0.15, -0.26, 1], "friction_coefficient": 0.3},
            {"point": [-0.015, -0.026, -0.095], "normal": [0.15, 0.26, 1], "friction_coefficient": 0.3},
        ],
        "force": [0.0, 0.0, -5.0], "moment": [0.0, 0.0, 0.0], "min_normal_force": 0.5,
    }
    res = planner.allocate(req, backend=name)
    assert res.status.is_infeasible, res.status
    assert res.diagnosis is not None


def test_two_contacts_in_3d_cannot_make_a_moment_about_their_axis():
    req = {
        "contacts": [{"point": [-0.1, 0, 0], "normal": [1, 0, 0]},
                     {"point": [0.1, 0, 0], "normal": [-1, 0, 0]}],
        "force": [0, 0, 2.0], "moment": [0.3, 0, 0], "critical_force": 5.0,
    }
    res = planner.allocate(req, backend="cvxpy:CLARABEL")
    assert res.status.is_infeasible
    assert "balance" in res.diagnosis.constraint


def test_closed_form_refuses_problems_it_cannot_solve():
    req = _grasp3d(np.random.default_rng(0))
    with pytest.raises(ProblemError, match="one-dimensional null space"):
        planner.allocate(req, backend="closed-form")


def test_unknown_backend_names_the_installed_ones(short_request):
    with pytest.raises(SolverNotFound) as exc:
        planner.plan(short_request, backend="cvxpy:GUROBI")
    assert "closed-form" in str(exc.value) and "batched:osqp" in str(exc.value)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.05, 1.5), st.floats(0.5, 30.0), st.floats(-0.6, 1.2),
       st.tuples(st.floats(-20, 20), st.floats(-20, 20)))
def test_property_backends_agree_on_generated_planar_loads(mu, fcc, tilt, load):
    prob = _planar_problem(mu=mu, fcc=fcc, tilt=np.array([tilt]), load=load)
    ref = get_backend("closed-form").solve(prob)
    for name in ("qpsolvers:quadprog", "batched:clarabel", "qpsolvers:daqp"):  # all required
        sol = get_backend(name).solve(prob)
        assert sol.infeasible()[0] == ref.infeasible()[0], (name, sol.status, ref.status)
        if not ref.infeasible()[0]:
            scale = 1 + np.abs(ref.x).max()
            assert np.abs(sol.x - ref.x).max() <= 1e-6 * scale


def test_a_degenerate_sample_does_not_change_the_others():
    """Sample 0's contacts coincide (2e-10 rad apart); sample 1 is a grasp with a moment.

    The degenerate sample is flagged with its own diagnosis; sample 1 is solved exactly as
    it would be alone (it once lost its moment row to its neighbour's rank)."""
    from planner.allocation import diagnose

    R = 0.11

    def pair(a1, a2):
        n = np.array([[np.cos(a1), np.sin(a1)], [np.cos(a2), np.sin(a2)]])
        return -R * n, n

    P0, N0 = pair(np.pi / 2 - 1e-10, np.pi / 2 + 1e-10)
    P1, N1 = pair(0.2, np.pi - 0.2)
    points, normals = np.stack([P0, P1]), np.stack([N0, N1])
    force, moment = np.array([[0, 4.2], [0, 4.2]]), np.array([[0.0], [0.05]])
    both = build_problem(points, normals, np.array([1.0, 1.0]), force, moment,
                         critical_force=np.full(2, 1.0))
    alone = build_problem(points[1:], normals[1:], np.array([1.0, 1.0]), force[1:], moment[1:],
                          critical_force=np.full(1, 1.0))
    assert "degenerate" in diagnose(both, 0).message
    for name in ("closed-form", "qpsolvers:quadprog", "batched:clarabel", "cvxpy:CLARABEL"):
        sb, sa = get_backend(name).solve(both), get_backend(name).solve(alone)
        assert sb.status[0] == "infeasible" and np.all(np.isnan(sb.x[0]))
        assert sb.status[1] == sa.status[0] == "optimal", name
        np.testing.assert_allclose(sb.x[1], sa.x[0], atol=1e-7)


@pytest.mark.parametrize("mass", [1e2, 1e4, 1e5])
def test_closed_form_stays_accurate_under_heavy_loads(short_request, mass):
    """f_cc^d << |f_r| brings the contacts together (Figure 5(b)) and squares the
    conditioning of the normal equations; the closed form refines and checks itself."""
    req = {**short_request, "object": {"shape": {"kind": "circle", "radius": 0.11}, "mass": mass},
           "robots": None}  # the forces only: at 1e2 kg the palms are out of the arms' reach
    ref = planner.plan(req, backend="qpsolvers:quadprog")
    got = planner.plan(req)
    load = mass * 9.81
    assert got.status.value == "optimal"
    assert got.solver.max_balance_residual <= 1e-12 * load
    assert np.abs(got.array("f1") - ref.array("f1")).max() <= 1e-9 * load


def test_inaccurate_solves_are_flagged_per_sample(short_request):
    req = {**short_request, "backend_options": {"tolerance": 1e-14, "max_iterations": 2}}
    p = planner.plan(req, backend="cvxpy:CLARABEL")
    assert p.status.value != "optimal"
    assert "ok" not in set(p.sample_status.tolist())


def test_allocation_reports_the_friction_model_and_its_conservatism():
    req = _grasp3d(np.random.default_rng(0))
    soc = planner.allocate(req, backend="cvxpy:CLARABEL")
    pyr = planner.allocate({**req, "backend_options": {"cone_facets": 6}}, backend="qpsolvers:quadprog")
    assert soc.friction_model == "soc" and soc.friction_conservatism == 0.0
    assert pyr.friction_model == "pyramid"
    assert abs(pyr.friction_conservatism - (1 - np.cos(np.pi / 6))) < 1e-15
