"""The problem builder (planner/force_problem.py) on small hand-made inputs.

Written against the mutants of `make mutate` that survived: the shrunk cones of
``with_friction`` (used by max_margin) against a fresh build at the new mu for every cone
kind, the row names that a diagnosis prints, the placeholder of a degenerate sample
(feasible at x = 0, Eqs. (15)-(16) rows of zeros), the inconsistency screen of the
balance rows per sample (Eqs. (29)-(30)) and the errors' fields.
"""

import numpy as np
import pytest

from planner.errors import ProblemError
from planner.force_problem import build_problem, residuals

PTS3 = np.array([[[-0.1, 0.0, 0.0], [0.1, 0.02, 0.0], [0.0, -0.1, 0.03]]])
NRM3 = -PTS3 / np.linalg.norm(PTS3, axis=-1, keepdims=True)


def _spatial(mu, cone, facets=8):
    return build_problem(PTS3, NRM3, mu, np.array([[0.0, 0.5, 3.0]]),
                         np.array([[0.0, 0.01, 0.1]]), min_normal_force=0.2, cone=cone,
                         facets=facets)


@pytest.mark.parametrize("cone, facets", [("exact", 8), ("pyramid", 6), ("pyramid", 8)])
def test_with_friction_is_the_problem_built_at_the_new_mu(cone, facets):
    """Eq. (16) with mu_k replaced: only the cone rows change (max_margin's shrunk cones)."""
    mu, new = np.array([0.5, 0.6, 0.7]), np.array([[0.2, 0.35, 0.1]])
    shrunk = _spatial(mu, cone, facets).with_friction(new)
    fresh = _spatial(new[0], cone, facets)
    for name in ("A", "b", "G", "h", "C", "c"):
        np.testing.assert_allclose(getattr(shrunk, name), getattr(fresh, name), atol=1e-15,
                                   err_msg=name)
    np.testing.assert_array_equal(shrunk.mu, new)
    assert shrunk.row_labels == fresh.row_labels and shrunk.facets == fresh.facets


def test_planar_with_friction_and_its_error():
    pts = np.array([[[-0.1, 0.0], [0.1, 0.0]]])
    nrm = np.array([[[1.0, 0.2], [-1.0, 0.3]]])
    args = (np.array([[0.0, 2.0]]), np.array([[0.01]]))
    base = build_problem(pts, nrm, np.full(2, 0.8), *args, critical_force=np.array([1.0]))
    fresh = build_problem(pts, nrm, np.array([0.3, 0.4]), *args, critical_force=np.array([1.0]))
    np.testing.assert_allclose(base.with_friction(np.array([[0.3, 0.4]])).G, fresh.G, atol=1e-15)
    bare = base.subset(slice(None))
    bare.normals = None
    with pytest.raises(ProblemError) as exc:
        bare.with_friction(np.array([[0.3, 0.4]]))
    assert (exc.value.field, exc.value.message) == (
        "objective", "the problem carries no contact geometry")


def test_row_and_cone_labels_name_the_equations():
    spatial = _spatial(np.full(3, 0.5), "exact")
    assert spatial.soc_labels == [(k, "friction cone (16)") for k in range(3)]
    assert spatial.row_labels == [(k, "unilateral (15)") for k in range(3)]
    pyramid = _spatial(np.full(3, 0.5), "pyramid", 4)
    assert pyramid.row_labels[:4] == [(0, f"friction facet {j} (16)") for j in range(4)]
    pts = np.array([[[-0.1, 0.0], [0.1, 0.0]]])
    planar = build_problem(pts, np.array([[[1.0, 0.0], [-1.0, 0.0]]]), np.full(2, 0.5),
                           np.array([[0.0, 2.0]]), np.zeros((1, 1)),
                           critical_force=np.array([1.0]), min_normal_force=0.1)
    assert planar.row_labels == [
        (0, "friction edge + (16)"), (0, "friction edge - (16)"),
        (1, "friction edge + (16)"), (1, "friction edge - (16)"),
        (0, "unilateral (15)"), (1, "unilateral (15)"),
        (0, "critical force f1.e12 >= f_cc (33)"), (1, "critical force -f2.e12 >= f_cc (34)")]


def test_builder_errors_name_their_field():
    three = build_problem  # a critical force needs exactly two contacts
    with pytest.raises(ProblemError) as exc:
        three(np.zeros((1, 3, 2)) + [[[0, 0], [1, 0], [0, 1]]], np.tile([1.0, 0.0], (1, 3, 1)),
              np.full(3, 0.5), np.array([[0.0, 1.0]]), np.zeros((1, 1)),
              critical_force=np.array([1.0]))
    assert (exc.value.field, exc.value.message) == (
        "critical_force", "defined for exactly two contacts (Eq. 19)")
    with pytest.raises(ProblemError) as exc:  # coincident contacts: e12 undefined
        build_problem(np.array([[[0.1, 0.0], [0.1, 0.0]]]), np.array([[[1.0, 0.0], [-1.0, 0.0]]]),
                      np.full(2, 0.5), np.array([[0.0, 1.0]]), np.zeros((1, 1)),
                      critical_force=np.array([1.0]))
    assert (exc.value.field, exc.value.message) == (
        "contacts", "the two contacts coincide, so e12 is undefined")


def test_degenerate_placeholder_is_trivially_feasible_and_leaves_the_others_alone():
    """A 3D exact-cone pair batch with one coincident sample (Figure 5(b)): the
    placeholder rows hold at x = 0 (zero residual), and the other sample is the problem
    built alone."""
    pts = np.array([[[-0.1, 0, 0], [0.1, 0, 0]], [[0.1, 0, 0], [0.1, 0, 0]]])
    nrm = np.array([[[1.0, 0, 0], [-1.0, 0, 0]], [[-1.0, 0, 0], [-1.0, 0, 0]]])
    args = (np.full(2, 0.5), np.array([[0, 0, 2.0]] * 2), np.zeros((2, 3)))
    prob = build_problem(pts, nrm, *args)
    assert prob.degenerate.tolist() == [False, True] and prob.has_soc
    bal, viol = residuals(prob, np.zeros((2, 6)))
    assert bal[1] == 0.0 and viol[1] == 0.0
    assert np.all(prob.c[1] == 0.0) and np.all(prob.C[1] == 0.0) and np.all(prob.G[1] == 0.0)
    alone = build_problem(pts[:1], nrm[:1], args[0], args[1][:1], args[2][:1])
    for name in ("A", "b", "G", "h", "C", "c"):
        np.testing.assert_allclose(getattr(prob, name)[0], getattr(alone, name)[0], atol=1e-14)


def test_inconsistent_balance_is_screened_relative_to_each_samples_load():
    """Two spatial contacts cannot make a moment about e12: a 1e-6 N m one is an
    inconsistency next to a load of 2 N, even when another sample of the batch carries
    2e4 N (its tolerance is its own, 1e-9 (1 + |b|))."""
    pts = np.array([[[-0.1, 0, 0], [0.1, 0, 0]]] * 2)
    nrm = np.array([[[1.0, 0, 0], [-1.0, 0, 0]]] * 2)
    moment = np.array([[1e-6, 0.0, 0.0], [0.0, 0.0, 0.0]])
    prob = build_problem(pts, nrm, np.full(2, 0.5), np.array([[0, 0, 2.0], [0, 0, 2e4]]), moment,
                         cone="pyramid")
    assert prob.infeasible_equalities[0] == pytest.approx(1e-6, rel=1e-6)
    assert prob.infeasible_equalities[1] == 0.0


@pytest.mark.parametrize("cone", ["exact", "pyramid"])
def test_with_friction_keeps_a_degenerate_samples_placeholder(cone):
    """A batch of the grasp above and one whose three contacts coincide (rank 3 < 6 of
    Eqs. (29)-(30), flagged degenerate): shrinking the cones changes the good sample's cone
    rows as a fresh build at the new mu does, and leaves the other's trivially feasible
    placeholder (zero cone rows) as it was, finite."""
    pts = np.concatenate([PTS3, np.zeros((1, 3, 3)) + [0.0, 0.0, 0.1]])
    nrm = np.concatenate([NRM3, NRM3])

    def build(mu):
        return build_problem(pts, nrm, mu, np.array([[0.0, 0.5, 3.0]] * 2),
                             np.array([[0.0, 0.01, 0.1]] * 2), min_normal_force=0.2, cone=cone)

    mu, new = np.array([0.5, 0.6, 0.7]), np.array([[0.2, 0.35, 0.1]] * 2)
    base = build(mu)
    assert base.degenerate.tolist() == [False, True]
    shrunk, fresh = base.with_friction(new), build(new[0])
    for name in ("G", "h", "C", "c"):
        np.testing.assert_allclose(getattr(shrunk, name), getattr(fresh, name), atol=1e-15,
                                   err_msg=name)
    assert not np.any(shrunk.G[1]) and not np.any(shrunk.c[1])
    assert shrunk.mu.dtype == float


def test_the_rank_screen_is_per_sample_in_a_batch_of_small_grasps():
    """Twelve planar pairs 4 cm apart (det A A' ~ 1e-5 each) and one pair whose contacts
    coincide at (0.07, -0.02) m, where det A A' = 0 but rounds to +1.3e-18: the screen
    det > 1e-12 prod(diag A A') (Hadamard) must compare each sample with its own diagonal,
    or the batch's tiny product of diagonals lets the coincident pair through unflagged.
    Its rank, by numpy's SVD, is 2 of 3 (Figure 5(b))."""
    good = np.tile([[-0.02, 0.0], [0.02, 0.0]], (12, 1, 1))
    pts = np.concatenate([good, np.tile([0.07, -0.02], (1, 2, 1))])
    nrm = np.tile([[1.0, 0.1], [-1.0, 0.1]], (13, 1, 1))
    problem = build_problem(pts, nrm, np.full(2, 0.5), np.tile([0.0, 1.0], (13, 1)),
                            np.zeros((13, 1)))
    A = np.zeros((13, 3, 4))
    A[:, 0, [0, 2]] = A[:, 1, [1, 3]] = 1.0
    A[:, 2] = np.stack([-pts[:, 0, 1], pts[:, 0, 0], -pts[:, 1, 1], pts[:, 1, 0]], axis=1)
    rank = np.linalg.matrix_rank(A)
    assert rank.tolist() == [3] * 12 + [2]
    assert problem.degenerate is not None and problem.degenerate.tolist() == (rank < 3).tolist()


def test_a_large_consistent_load_is_not_called_inconsistent():
    """Two spatial contacts, off the axes, loaded by forces they can make (f_1 + f_2 and
    p_1 x f_1 + p_2 x f_2 of chosen forces of ~1e4 N, so consistent by construction): the
    round-off left after projecting b on the balance rows is far below 1e-9 (1 + |b|), and
    nothing is flagged (a tolerance that shrank with the load would flag it)."""
    pts = np.array([[[-0.07, 0.03, 0.011], [0.09, -0.02, 0.05]]])
    nrm = -pts / np.linalg.norm(pts, axis=-1, keepdims=True)
    f = np.array([[3e3, -7e3, 9e3], [-2e3, 8e3, 6e3]])
    force, moment = f.sum(axis=0)[None], np.cross(pts[0], f).sum(axis=0)[None]
    prob = build_problem(pts, nrm, np.full(2, 0.5), force, moment, cone="pyramid")
    assert prob.A.shape[1] == 5  # the moment about e12 was dropped as dependent
    resid = np.linalg.norm(np.einsum("nmk,k->nm", prob.A, f.ravel()) - prob.b)
    assert resid < 1e-9 and prob.infeasible_equalities.tolist() == [0.0]


def test_the_pyramid_has_eight_facets_by_default():
    prob = build_problem(PTS3, NRM3, np.full(3, 0.5), np.array([[0.0, 0.5, 3.0]]),
                         np.array([[0.0, 0.01, 0.1]]), cone="pyramid")
    assert prob.facets == 8 and prob.G.shape[1] == 3 * 8 + 3  # facets, then Eq. (15) rows


def _error(*args, **kw):
    with pytest.raises(ProblemError) as exc:
        build_problem(*args, **kw)
    return exc.value.field, exc.value.message


def test_input_checks_name_the_field_and_the_problem():
    pts, nrm = np.array([[[-0.1, 0.0], [0.1, 0.0]]]), np.array([[[1.0, 0.0], [-1.0, 0.0]]])
    load = (np.full(2, 0.5), np.array([[0.0, 1.0]]), np.zeros((1, 1)))
    assert _error(np.zeros((1, 2, 4)), np.ones((1, 2, 4)), *load) == (
        "points", "must have shape (N, l, 2 or 3), got (1, 2, 4)")
    assert _error(np.zeros((1, 0, 2)), np.zeros((1, 0, 2)), *load)[0] == "points"
    assert _error(pts, nrm[:, :1], *load) == (
        "normals", "must have the shape of points (1, 2, 2), got (1, 1, 2)")
    field, message = _error(pts, nrm, np.full(3, 0.5), *load[1:])
    assert field == "" and message.startswith("inputs do not match 1 samples of 2 contacts in 2D: ")
    assert _error(pts, nrm, *load[:2], np.zeros((1, 2))) == ("moment", "needs 1 component(s) in 2D")
    assert _error(np.pad(pts, ((0, 0), (0, 0), (0, 1))), np.pad(nrm, ((0, 0), (0, 0), (0, 1))),
                  load[0], np.zeros((1, 3)), np.zeros((1, 1))) == (
        "moment", "needs 3 component(s) in 3D")
    assert _error(pts + [np.nan, 0.0], nrm, *load) == ("points", "must be finite")
    # one palm is a valid (if rarely feasible) problem: Eqs. (29)-(30) with l = 1
    one = build_problem(pts[:, :1], nrm[:, :1], np.full(1, 0.5), np.array([[1.0, 0.0]]),
                        np.zeros((1, 1)))
    assert one.n == 2 and one.contacts == 1


def test_more_input_checks_and_a_frictionless_palm_is_allowed():
    pts, nrm = np.array([[[-0.1, 0.0], [0.1, 0.0]]]), np.array([[[1.0, 0.0], [-1.0, 0.0]]])
    load = (np.array([[0.0, 1.0]]), np.zeros((1, 1)))
    assert _error(pts, nrm * [[[0.0], [1.0]]], np.full(2, 0.5), *load) == (
        "normals", "must not be zero")
    assert _error(pts, nrm, np.array([0.5, -0.1]), *load) == (
        "mu", "friction coefficients must not be negative")
    assert _error(pts, nrm, np.full(2, 0.5), np.array([[np.inf, 1.0]]), load[1]) == (
        "force", "must be finite")
    assert build_problem(pts, nrm, np.zeros(2), *load).mu.tolist() == [[0.0, 0.0]]


def test_the_balance_residual_of_an_inconsistent_sample_is_that_of_eqs_29_30():
    """Two spatial palms on the x axis and a 1e-6 N m moment about it, which they cannot
    make: forces meeting every other balance row, f_1 = f_2 = (0, 0, 1) N, still miss
    Eq. (30) by 1e-6 N m (by hand), and residuals() says so."""
    pts = np.array([[[-0.1, 0, 0], [0.1, 0, 0]]])
    nrm = np.array([[[1.0, 0, 0], [-1.0, 0, 0]]])
    prob = build_problem(pts, nrm, np.full(2, 0.5), np.array([[0, 0, 2.0]]),
                         np.array([[1e-6, 0.0, 0.0]]), cone="pyramid")
    x = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]])
    assert np.abs(np.einsum("nmk,nk->nm", prob.A, x) - prob.b).max() < 1e-15
    bal, _ = residuals(prob, x)
    assert bal[0] == pytest.approx(1e-6, rel=1e-6)
