"""The weighted objective (planner/objectives.py) against an independent cvxpy model.

Written against the mutants that survived `make mutate`: the weighted answer where a
friction cone binds (the scaled inequality rows matter), and the internal-force target
per sample of a batch. Round 2 (issue 8 item 7): max_margin on a planar pair whose normals
can carry the load alone (the margin's maximum atan(mu) is reached with each force along
its normal, Section 4) and on palms facing each other (Figure 5(a), at the bound), the
feasibility screen of the bisection per sample, the normal-force bound rows, the
weighted objective with an extra linear cost, and the errors' fields.
"""

import cvxpy as cp
import numpy as np
import pytest

from planner import objectives
from planner.backends import get_backend
from planner.errors import ProblemError
from planner.force_problem import build_problem, residuals
from planner.force_solution import ForceSolution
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


C30, S30 = np.cos(np.pi / 6), np.sin(np.pi / 6)
PTS = np.array([[-0.1, 0.0], [0.1, 0.0]])
NRM = np.array([[C30, S30], [-C30, S30]])  # inward normals tilted 30 deg up


def _pair(loads, fcc=None, mu=0.5):
    """The tilted pair under vertical loads (N,) [N]: f_k = F n_k balances (0, F)."""
    n = len(loads)
    force = np.column_stack([np.zeros(n), loads])
    return build_problem(np.tile(PTS, (n, 1, 1)), np.tile(NRM, (n, 1, 1)), np.full(2, mu),
                         force, np.zeros((n, 1)), critical_force=fcc)


def test_max_margin_puts_each_force_along_its_normal_at_any_load_scale():
    """Both margins reach atan(mu) with f_k = F n_k; at F = 200 N the normal forces are far
    above 1e4 / (load scale) but far below 1e4 x (load scale): bounded, no UnboundedMargin.
    A pulling load has no answer: its margin is NaN."""
    problem = _pair(np.array([200.0, 1.0, -5.0]))
    sol = objectives.solve(get_backend("closed-form"), problem, "max_margin")
    want = np.concatenate([200.0 * NRM.ravel(), NRM.ravel()])
    np.testing.assert_allclose(sol.x[:2].ravel(), want, atol=1e-4 * 200)
    assert set(sol.extras) >= {"objective", "margin", "bisection_steps"}
    assert sol.extras["objective"] == "max_margin" and sol.extras["bisection_steps"] > 10
    margin = sol.extras["margin"]
    np.testing.assert_allclose(margin[:2], np.arctan(0.5), atol=2e-6)
    assert np.isnan(margin[2]) and sol.status[2] == "infeasible"
    np.testing.assert_allclose(margin[:2], objectives.friction_margins(
        problem, sol.x)[:2].min(axis=1), atol=1e-9)  # the margin claimed is the one achieved
    assert sol.status[:2].tolist() == ["optimal", "optimal"]
    assert sol.solve_time_s >= 0.0 and sol.build_time_s >= 0.0


def test_max_margin_with_a_bound_takes_the_bound_not_the_runaway_screen():
    """A normal-force bound far above the load scale: the answer stays f_k = F n_k and
    the runaway screen (meant for the unbounded case only) does not fire."""
    problem = _pair(np.array([2.0]))
    sol = objectives.solve(get_backend("closed-form"), problem,
                           Objective(kind="max_margin", max_normal_force=1e6))
    np.testing.assert_allclose(sol.x[0], 2.0 * NRM.ravel(), atol=1e-5)


def _fs(x, status):
    n = len(x)
    return ForceSolution(np.asarray(x, dtype=float), np.array(status), np.zeros(n, dtype=int),
                         0.0, 0.0, "test", "0")


def test_feasibility_screen_is_per_sample_and_relative_to_each_load():
    """FEASIBLE_TOL (1e-6) times each sample's own 1 + max|b| + max|h|."""
    problem = _pair(np.array([1.0, 100.0, 1.0, 0.0, 40.0]),
                    fcc=np.array([0.0, 0.0, 0.0, 0.0, 300.0]))
    x = get_backend("closed-form").solve(problem).x
    x[0] *= 1 + 5e-6  # balance off by 5e-6 N on a 2 N scale: out
    x[1] *= 1 + 5e-7  # 5e-5 N on a 101 N scale: in
    x[3] = np.nan  # nothing found (the load is zero: 0 would balance)
    bal, viol = residuals(problem, np.nan_to_num(x))
    assert bal[0] == pytest.approx(5e-6) and bal[1] == pytest.approx(5e-5) and viol.max() < 1e-12
    status = ["optimal", "optimal", "max_iterations", "optimal", "inaccurate"]
    got = objectives._feasible(problem, _fs(x, status))
    assert got.tolist() == [False, True, False, False, True]


def test_normal_force_bound_rows_by_hand():
    problem = _pair(np.array([2.0, 3.0]))
    out = objectives.with_normal_force_bound(problem, 7.5)
    p = problem.G.shape[1]
    assert out.G.shape == (2, p + 2, 4) and out.h.shape == (2, p + 2)
    np.testing.assert_array_equal(out.G[:, :p], problem.G)
    np.testing.assert_allclose(out.G[:, p:], [[np.r_[NRM[0], 0, 0], np.r_[0, 0, NRM[1]]]] * 2)
    np.testing.assert_array_equal(out.h[:, p:], 7.5)
    assert out.row_labels == problem.row_labels + [(0, "max normal force"),
                                                   (1, "max normal force")]
    assert problem.G.shape[1] == p  # the input is not changed


def test_weighted_keeps_an_existing_linear_cost():
    """minimise 1/2 sum w_k |f_k - f_k^0|^2 + q . f: the problem's own q is priced too."""
    problem = _pair(np.array([4.0]))  # one squeeze left free: q moves it
    problem.q = np.array([[0.5, -1.0, 2.0, 0.3]])
    w = np.array([1.0, 9.0])
    f0 = np.array([[3.0, 2.0], [-3.0, 2.0]])  # inside the cones: q shifts the squeeze
    sol = objectives.solve(get_backend("cvxpy:CLARABEL"), problem,
                           Objective(kind="weighted", weights=w.tolist(), target_forces=f0.tolist()))
    f = cp.Variable(4)
    W = np.repeat(w, 2)
    cp.Problem(cp.Minimize(0.5 * cp.sum(cp.multiply(W, cp.square(f - f0.ravel())))
                           + problem.q[0] @ f),
               [problem.A[0] @ f == problem.b[0], problem.G[0] @ f <= problem.h[0]]
               ).solve(solver=cp.CLARABEL)
    np.testing.assert_allclose(sol.x[0], f.value, atol=1e-5)
    np.testing.assert_allclose(sol.x[0], [3.15, 2.0, -3.15, 2.0], atol=1e-5)  # by hand
    assert sol.status[0] == "optimal" and sol.solver and sol.solver_version
    assert "residuals" not in sol.extras  # those of the scaled rows, not of f


def test_internal_force_target_of_three_samples():
    """f^0 = (f_I/2 e12, -f_I/2 e12), e12 of each sample normalised on its own."""
    pts = np.array([[[-0.1, 0.0], [0.1, 0.0]], [[0.0, -0.3], [0.0, 0.1]],
                    [[0.0, 0.0], [0.3, 0.4]]])
    nrm = np.array([[[1.0, 0.0], [-1.0, 0.0]], [[0.0, 1.0], [0.0, -1.0]],
                    [[0.6, 0.8], [-0.6, -0.8]]])
    problem = build_problem(pts, nrm, np.full(2, 0.8), np.array([[0.0, 1.0]] * 3),
                            np.zeros((3, 1)))
    target = objectives._target(problem, Objective(kind="weighted", internal_force=4.0))
    np.testing.assert_allclose(target, [[2, 0, -2, 0], [0, 2, 0, -2], [1.2, 1.6, -1.2, -1.6]])


def test_objective_errors_name_their_field():
    problem = _pair(np.array([2.0]))
    cf = get_backend("closed-form")
    with pytest.raises(objectives.UnsupportedObjective) as exc:
        objectives.solve(cf, problem, "weighted")
    e = exc.value
    assert (e.objective, e.backend, e.field) == ("weighted", "closed-form", "objective")
    assert "cvxpy:CLARABEL" in e.supported_by and "closed-form" not in e.supported_by
    assert e.message.endswith("backends that do: " + ", ".join(e.supported_by))
    with pytest.raises(ProblemError) as exc:
        objectives.as_objective("softest")
    assert exc.value.field == "objective" and "one of min_norm, max_margin, weighted" in str(exc.value)
    u = objectives.UnboundedMargin(12345.0)
    assert u.field == "objective.max_normal_force" and "reached 1.23e+04 N" in u.message
    assert u.message.startswith("the smallest friction margin keeps rising as the contacts "
                                "squeeze harder (normal forces")
    assert u.message.endswith("give objective.max_normal_force [N] to bound the squeeze")
    clarabel = get_backend("cvxpy:CLARABEL")
    with pytest.raises(ProblemError) as exc:
        objectives.solve(clarabel, problem, Objective(kind="weighted", weights=[1.0, 2.0, 3.0]))
    assert exc.value.field == "objective.weights"
    assert exc.value.message == "needs one weight per contact (2), got 3"
    with pytest.raises(ProblemError) as exc:
        objectives.solve(clarabel, problem, Objective(kind="weighted", target_forces=[[1.0, 0.0]]))
    assert exc.value.field == "objective.target_forces"
    assert exc.value.message == "needs 2 forces of 2 components, got shape (1, 2)"
    three = build_problem(np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]]),
                          np.array([[[1.0, 0.0], [-1.0, 0.0], [0.0, -1.0]]]), np.full(3, 0.5),
                          np.array([[0.0, 1.0]]), np.zeros((1, 1)))
    with pytest.raises(ProblemError) as exc:
        objectives._target(three, Objective(kind="weighted", internal_force=1.0))
    assert exc.value.field == "objective.internal_force"
    assert exc.value.message == "defined for exactly two contacts (Eq. (18))"
    for missing in ("normals", "mu"):
        bare = problem.subset(slice(None))
        setattr(bare, missing, None)
        with pytest.raises(ProblemError) as exc:
            objectives.friction_margins(bare, np.zeros((1, 4)))
        assert (exc.value.field, exc.value.message) == (
            "objective", "the problem carries no contact geometry")


def test_max_margin_of_palms_facing_each_other_sits_at_the_bound():
    """Figure 5(a): palms facing under a 1 N weight; the margin atan(mu) - atan(0.5 / F) keeps
    rising with the squeeze F, so with f_n <= 1e5 N the answer squeezes to (nearly) the
    bound, far beyond the runaway screen of the unbounded case, which must not fire."""
    p = build_problem(np.array([PTS]), np.array([[[1.0, 0.0], [-1.0, 0.0]]]), np.full(2, 0.5),
                      np.array([[0.0, 1.0]]), np.zeros((1, 1)))
    sol = objectives.solve(get_backend("closed-form"), p,
                           Objective(kind="max_margin", max_normal_force=1e5))
    F = sol.x[0, 0]
    assert 5e4 < F <= 1e5 + 1e-6 and sol.x[0, 2] == pytest.approx(-F)
    np.testing.assert_allclose(sol.x[0, [1, 3]], 0.5, atol=1e-9)
    assert sol.extras["margin"][0] == pytest.approx(np.arctan(0.5) - np.arctan(0.5 / 1e5), abs=5e-7)
    with pytest.raises(objectives.UnboundedMargin):
        objectives.solve(get_backend("closed-form"), p, "max_margin")
