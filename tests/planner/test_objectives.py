"""Allocation objectives (planner.objectives) and the array API planner.allocate(points, ...)."""

import numpy as np
import pytest

import planner
from planner.backends import available_backends, get_backend
from planner.errors import ProblemError
from planner.force_problem import build_problem
from planner.objectives import UnboundedMargin, UnsupportedObjective, friction_margins, solve

MU = 0.8
# one worker builds the spatial max-margin runs (module fixture), not each of the two
pytestmark = pytest.mark.xdist_group("planner-objectives")
FMAX = 20.0  # [N] the squeeze bound of the spatial grasps
CONIC = ["cvxpy:CLARABEL", "cvxpy:ECOS", "cvxpy:SCS"]
# Issue 10: balance below 1e-9 N on all three (ECOS solves in load units with its tolerance
# floor at 1e-10, planner.backends.ecos_), margins cross-checked against Clarabel's.
BALANCE_TOL = {"cvxpy:CLARABEL": 1e-9, "cvxpy:SCS": 1e-9, "cvxpy:ECOS": 1e-9}
MARGIN_AGREE = {"cvxpy:CLARABEL": 0.0, "cvxpy:SCS": 1e-6, "cvxpy:ECOS": 1e-6}


def grasp(seed: int, l: int):
    """l contacts around the equator of a 0.1 m sphere, normals through its centre [m, N, N m]."""
    rng = np.random.default_rng(seed)
    ang = 2 * np.pi * np.arange(l) / l + rng.uniform(-0.3, 0.3, l)
    elev = rng.uniform(-0.4, 0.4, l)
    d = np.stack([np.cos(ang) * np.cos(elev), np.sin(ang) * np.cos(elev), np.sin(elev)], axis=1)
    return 0.1 * d, -d, rng.normal(size=3) * 2.0, rng.normal(size=3) * 0.04


@pytest.fixture(scope="module", params=[(0, 3), (0, 4)], ids=["3-contact", "4-contact"])
def spatial(request):
    seed, l = request.param
    pts, nrm, f, m = grasp(seed, l)
    kw = {"min_normal_force": 1.0}
    base = planner.allocate(pts, nrm, MU, f, m, backend="cvxpy:CLARABEL", **kw)
    runs = {b: planner.allocate(pts, nrm, MU, f, m, backend=b, objective="max_margin",
                                max_normal_force=FMAX, **kw) for b in CONIC}
    return pts, nrm, f, m, base, runs


def test_max_margin_beats_min_norm_on_spatial_grasps(spatial):
    *_, base, runs = spatial
    assert base.status.value == "optimal"
    for name, res in runs.items():
        assert res.status.value == "optimal", name
        assert res.min_margin > base.min_margin + 0.1, (name, res.min_margin, base.min_margin)


def test_max_margin_is_balanced_and_inside_the_bounds(spatial):
    *_, runs = spatial
    for name, res in runs.items():
        assert res.balance_residual < BALANCE_TOL[name], (name, res.balance_residual)
        assert res.cone_violation < 1e-8, name
        assert np.all(res.normal_forces <= FMAX + 1e-6) and np.all(res.normal_forces >= 1.0 - 1e-6)


def test_max_margin_agrees_between_clarabel_ecos_and_scs(spatial):
    *_, runs = spatial
    ref = runs["cvxpy:CLARABEL"].min_margin
    for name, res in runs.items():
        assert abs(res.min_margin - ref) <= MARGIN_AGREE[name] + 2e-7, (name, res.min_margin, ref)


def test_no_balanced_perturbation_raises_the_smallest_margin(spatial):
    """Independent of the bisection: moving along the null space of the balance rows
    (Eqs. (29)-(30)) within the bounds never raises the smallest margin (the margin is
    quasi-concave, so a local maximum is the global one)."""
    pts, nrm, f, m, _, runs = spatial
    res = runs["cvxpy:CLARABEL"]
    prob = build_problem(pts[None], nrm[None], np.full(len(pts), MU), f[None], m[None],
                         min_normal_force=1.0)
    _, _, Vt = np.linalg.svd(prob.A[0])
    null = Vt[prob.A.shape[1]:]  # rows span the internal forces of Eq. (18)
    rng = np.random.default_rng(7)
    x = res.forces.reshape(-1)
    best = res.min_margin
    n_hat = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    for scale in (1e-4, 1e-3, 1e-2, 1e-1):
        steps = rng.normal(size=(500, null.shape[0])) @ null * scale
        y = x + steps
        fn = np.einsum("skd,kd->sk", y.reshape(500, len(pts), 3), n_hat)
        inside = np.all((fn >= 1.0) & (fn <= FMAX), axis=1)
        margins = friction_margins(prob.subset(np.zeros(500, int)), y).min(axis=1)
        assert np.all(margins[inside] <= best + 1e-6), (scale, margins[inside].max() - best)


def test_max_margin_without_a_bound_on_a_squeezable_grasp_asks_for_one():
    """Palms facing each other under a weight (Figure 5(a)): the margin rises forever with the squeeze."""
    with pytest.raises(UnboundedMargin) as err:
        planner.allocate([[-0.1, 0.0], [0.1, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], 0.5, [0.0, 4.2],
                         0.0, objective="max_margin")
    assert err.value.field == "objective.max_normal_force"
    bounded = planner.allocate([[-0.1, 0.0], [0.1, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], 0.5,
                               [0.0, 4.2], 0.0, objective="max_margin", max_normal_force=20.0)
    # The maximum sits on the bound; the answer is the least-norm one within 2e-7 rad of it,
    # which here (margin changes by 5e-3 rad per newton of squeeze) is ~3e-5 N short of it.
    assert abs(bounded.min_margin - (np.arctan(0.5) - np.arctan(2.1 / 20.0))) < 3e-7
    np.testing.assert_allclose(bounded.forces, [[20.0, 2.1], [-20.0, 2.1]], atol=1e-4)


# ----------------------------------------------------------------------------- planar


@pytest.mark.parametrize("backend", ["closed-form", "batched:clarabel"])
def test_max_margin_reproduces_the_paper_plan(short_request, backend):
    """Section 4: at the planned contacts the forces lie along the normals (friction angle 0,
    margin atan(mu)) with f_1.e12 = f_cc^d (Eq. (33))."""
    plan = planner.plan({**short_request, "objective": "max_margin"}, backend=backend)
    assert plan.status.value == "optimal"
    assert set(plan.sample_status.tolist()) == {"ok"}
    for col in ("friction_angle1", "friction_angle2"):
        assert np.abs(plan.array(col)).max() < 1e-6, col
    mu = short_request["friction_coefficient"]
    assert np.abs(plan.array("friction_margin") - np.arctan(mu)).max() < 1e-6
    assert np.abs(plan.array("f_cc") - plan.array("f_cc_desired")).max() < 1e-6
    ref = planner.plan(short_request, backend="closed-form")  # min_norm: the paper's forces too
    assert np.abs(plan.array("f1") - ref.array("f1")).max() < 1e-5


def _cradle(tilt=0.3, mu=0.6, fcc=1.0):
    n1 = np.array([np.cos(tilt), np.sin(tilt)])
    n2 = np.array([-np.cos(tilt), np.sin(tilt)])
    return np.array([-0.1 * n1, -0.1 * n2]), np.array([n1, n2]), mu, np.array([0.5, 4.2]), fcc


@pytest.mark.parametrize("backend", ["closed-form", "cvxpy:CLARABEL", "qpsolvers:quadprog"])
def test_planar_max_margin_minimises_the_largest_friction_angle(backend):
    """Off the planned contacts: a V cradle with a sideways load. A scan of the squeeze
    lambda along (e12, -e12) (Eq. (18)) finds the same largest smallest margin."""
    pts, nrm, mu, f, fcc = _cradle()
    res = planner.allocate(pts, nrm, mu, f, 0.0, critical_force=fcc, objective="max_margin",
                           max_normal_force=50.0, backend=backend)
    base = planner.allocate(pts, nrm, mu, f, 0.0, critical_force=fcc, backend=backend)
    e12 = (pts[1] - pts[0]) / np.linalg.norm(pts[1] - pts[0])
    lam = np.linspace(-60, 60, 240001)
    x = base.forces.reshape(-1)[None] + lam[:, None] * np.r_[e12, -e12][None] / np.sqrt(2)
    prob = build_problem(pts[None], nrm[None], [mu, mu], f[None], [[0.0]], critical_force=[fcc])
    f3 = x.reshape(-1, 2, 2)
    fn = np.einsum("skd,kd->sk", f3, nrm)
    ok = (np.einsum("sd,d->s", f3[:, 0], e12) >= fcc) & (-np.einsum("sd,d->s", f3[:, 1], e12) >= fcc)
    ok &= np.all((fn <= 50.0) & (fn >= 0), axis=1)
    scan = friction_margins(prob.subset(np.zeros(len(lam), int)), x).min(axis=1)[ok].max()
    assert res.status.value == "optimal"
    assert abs(res.min_margin - scan) < 1e-5
    assert res.min_margin > base.min_margin + 0.01
    assert res.balance_residual < 1e-8  # Clarabel's 1e-9 is relative to the ~7 N load


# ----------------------------------------------------------------------------- weighted


def test_weighted_chooses_the_internal_force_of_eq18():
    pts, nrm, mu, f, _ = _cradle(tilt=0.0)
    res = planner.allocate(pts, nrm, mu, f, 0.0, objective="weighted", internal_force=30.0,
                           backend="cvxpy:CLARABEL")
    e12 = (pts[1] - pts[0]) / np.linalg.norm(pts[1] - pts[0])
    assert abs((res.forces[0] - res.forces[1]) @ e12 - 30.0) < 1e-6  # Eq. (18)
    assert res.balance_residual < 1e-9


@pytest.mark.parametrize("backend", ["cvxpy:CLARABEL", "qpsolvers:quadprog", "batched:osqp"])
def test_weighted_is_the_weighted_projection_when_no_bound_binds(backend):
    """Without binding bounds: f = argmin 1/2 sum w_k |f_k - f_k^0|^2 s.t. A f = b, by KKT."""
    pts, nrm, f, m = grasp(1, 3)
    w = np.array([1.0, 4.0, 0.25])
    f0 = 6.0 * nrm  # a squeeze along the normals
    res = planner.allocate(pts, nrm, MU, f, m, objective="weighted", weights=w,
                           target_forces=f0, backend=backend)
    prob = build_problem(pts[None], nrm[None], np.full(3, MU), f[None], m[None])
    A, b = prob.A[0], prob.b[0]
    W = np.repeat(w, 3)
    # KKT: W (x - x0) + A^T y = 0, A x = b  ->  x = x0 - W^-1 A^T (A W^-1 A^T)^-1 (A x0 - b)
    x0 = f0.reshape(-1)
    Wi = 1.0 / W
    x = x0 - Wi * (A.T @ np.linalg.solve((A * Wi) @ A.T, A @ x0 - b))
    assert res.status.value == "optimal"
    assert np.abs(res.forces.reshape(-1) - x).max() < 1e-5
    assert res.cone_violation < 1e-8 and np.min(res.margins) > 0  # no bound binds


def test_closed_form_refuses_weighted_by_name():
    pts, nrm, mu, f, _ = _cradle()
    with pytest.raises(UnsupportedObjective) as err:
        planner.allocate(pts, nrm, mu, f, 0.0, objective="weighted", backend="closed-form")
    e = err.value
    assert isinstance(e, ProblemError) and e.field == "objective"
    assert "closed-form" in str(e) and "cvxpy:CLARABEL" in str(e)
    assert "closed-form" not in e.supported_by
    assert set(e.supported_by) == {b for b in available_backends()
                                   if "weighted" in get_backend(b).capabilities.objectives}
    req = {"contacts": [{"point": p.tolist(), "normal": n.tolist(), "friction_coefficient": mu}
                        for p, n in zip(pts, nrm)], "force": f.tolist(), "objective": "weighted"}
    with pytest.raises(ProblemError) as err2:
        planner.allocate(req)  # the request's default backend is closed-form
    assert err2.value.field == "objective"


@pytest.mark.parametrize("name", ["closed-form", "cvxpy:CLARABEL", "qpsolvers:osqp", "batched:osqp"])
def test_min_norm_objective_is_the_backend_itself(name):
    pts, nrm, mu, f, fcc = _cradle()
    prob = build_problem(pts[None], nrm[None], [mu, mu], f[None], [[0.0]], critical_force=[fcc])
    be = get_backend(name)
    np.testing.assert_array_equal(solve(be, prob, "min_norm").x, be.solve(prob).x)


def test_objective_options_belong_to_their_objective():
    req = {"contacts": [{"point": [-0.1, 0], "normal": [1, 0]}, {"point": [0.1, 0], "normal": [-1, 0]}],
           "force": [0, 4.2], "objective": {"kind": "min_norm", "weights": [1, 2]}}
    with pytest.raises(ProblemError) as err:
        planner.allocate(req)
    assert err.value.field == "objective" and "weights" in str(err.value)
    with pytest.raises(ProblemError) as err:
        planner.allocate({**req, "objective": {"kind": "weighted", "weights": [1, 2, 3]}},
                         backend="cvxpy:CLARABEL")
    assert err.value.field == "objective.weights"


# ----------------------------------------------------------------------------- array API


def test_array_api_in_3d_returns_forces_margins_status_and_residuals():
    pts, nrm, f, m = grasp(2, 4)
    res = planner.allocate(pts, nrm, MU, f, m, min_normal_force=0.5)
    assert res.backend == "cvxpy:CLARABEL"  # the first installed backend that solves 3D
    assert res.forces.shape == (4, 3) and res.margins.shape == (4,)
    assert res.status.value == "optimal" and res.friction_model == "soc"
    assert res.balance_residual < 1e-9 and res.cone_violation < 1e-9
    assert np.allclose(res.forces.sum(axis=0), f, atol=1e-9)  # Eq. (29)
    assert np.allclose(np.cross(pts, res.forces).sum(axis=0), m, atol=1e-9)  # Eq. (30)
    np.testing.assert_allclose(res.margins, np.arctan(MU) - res.friction_angles)


def test_array_api_in_2d_matches_the_request_api():
    pts, nrm, mu, f, fcc = _cradle()
    res = planner.allocate(pts, nrm, mu, f, 0.0, critical_force=fcc)
    req = planner.allocate({"contacts": [{"point": p.tolist(), "normal": n.tolist(),
                                          "friction_coefficient": mu} for p, n in zip(pts, nrm)],
                            "force": f.tolist(), "critical_force": fcc})
    assert res.backend == "closed-form"
    np.testing.assert_array_equal(res.forces, np.array(req.forces))


def test_array_api_infeasible_has_a_diagnosis():
    pts, nrm, _, _f, _ = _cradle(tilt=np.pi / 3, mu=0.1, fcc=10.0)
    res = planner.allocate(pts, nrm, 0.1, [0.0, 4.2], 0.0, critical_force=10.0,
                           objective="max_margin")
    assert res.status.value == "infeasible" and res.diagnosis is not None


@pytest.mark.parametrize("args, field", [
    (([[0.0, 0.0]], [[1.0, 0.0]], 0.5, [0.0, 1.0]), "points"),
    (([[0.0, 0.0, 0.0, 0.0]] * 2, [[1.0, 0.0, 0, 0]] * 2, 0.5, [0.0, 1.0]), "points"),
    (([[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0]], 0.5, [0.0, 1.0]), "normals"),
    (([[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], 0.5, [0.0, np.nan]), "force"),
    (([[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], -0.5, [0.0, 1.0]), "mu"),
])
def test_array_api_bad_input_names_the_argument(args, field):
    with pytest.raises(ProblemError) as err:
        planner.allocate(*args)
    assert err.value.field == field


def test_comparison_of_a_spatial_allocation_defaults_to_a_reference_that_solves_it():
    pts, nrm, f, m = grasp(0, 3)
    req = {"contacts": [{"point": p.tolist(), "normal": n.tolist()} for p, n in zip(pts, nrm)],
           "force": f.tolist(), "moment": m.tolist(), "min_normal_force": 1.0}
    rep = planner.compare({"allocation": req}, backends=["closed-form", "cvxpy:CLARABEL",
                                                         "batched:clarabel"])
    assert rep.reference == "cvxpy:CLARABEL"
    rows = {r.name: r for r in rep.backends}
    assert rows["cvxpy:CLARABEL"].status.value == "optimal"
    assert rows["batched:clarabel"].max_force_deviation_n < 1e-5
    assert rows["closed-form"].status.value == "failed" and "planar" in rows["closed-form"].error
