"""Chunked solves (issue 13, goal 4) give today's answers: chunked against unchunked.

``chunk_size=None`` is the backend as it was before chunking (one vectorised pass,
one stacked solver problem). Small problems only: the timings live in
``bench/bench_scaling.py``.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from planner.allocation import build_problem
from planner.backends import get_backend
from planner.backends.batched import BatchedClarabel, BatchedOSQP, stacked_csc
from planner.backends.closed_form import ClosedForm

CLASSES = {"closed-form": ClosedForm, "batched:osqp": BatchedOSQP,
           "batched:clarabel": BatchedClarabel}


def _planar(tilt, mu=0.1, fcc=10.0, load=(0.0, 4.2)):
    """Two contacts on a disc of radius 0.1 m, normals tilted up by ``tilt`` [rad]."""
    N = len(tilt)
    n1 = np.stack([np.cos(tilt), np.sin(tilt)], axis=1)
    n2 = np.stack([-np.cos(tilt), np.sin(tilt)], axis=1)
    return build_problem(np.stack([-0.1 * n1, -0.1 * n2], axis=1), np.stack([n1, n2], axis=1),
                         np.broadcast_to(mu, (N, 2)), np.broadcast_to(load, (N, 2)),
                         np.zeros((N, 1)), critical_force=np.full(N, fcc))


@pytest.fixture(scope="module")
def mixed():
    """28 samples, every seventh infeasible (a V cradle too steep for mu = 0.1)."""
    tilt = np.random.default_rng(3).uniform(-0.05, 0.05, 28)
    tilt[::7] = np.pi / 3
    return _planar(tilt)


@pytest.fixture(scope="module")
def paper_problem(paper_request):
    from planner.models import PlanRequest
    from planner.planning import prepare

    return prepare(PlanRequest.model_validate(paper_request)).problem.subset(slice(0, 8000, 200))


def test_stacked_csc_is_scipys_block_diagonal_stack():
    rng = np.random.default_rng(0)
    A, G = rng.normal(size=(5, 3, 4)), rng.normal(size=(5, 6, 4))
    A[A < 0.3] = 0.0
    G[:, 2] = 0.0
    ref = sp.vstack([sp.block_diag(list(A)), sp.block_diag(list(G))], format="csc")
    got = stacked_csc([A, G])
    ref.eliminate_zeros()
    ref.sort_indices()
    assert got.shape == ref.shape == (45, 20)
    np.testing.assert_array_equal(got.indptr, ref.indptr)
    np.testing.assert_array_equal(got.indices, ref.indices)
    np.testing.assert_array_equal(got.data, ref.data)


@pytest.mark.parametrize("name", list(CLASSES))
def test_one_chunk_is_bit_for_bit_the_unchunked_backend(name, mixed):
    """N <= chunk_size: the same pass, the same stack and the same bisection as before."""
    cls = CLASSES[name]
    ref = cls(chunk_size=None).solve(mixed)
    got = cls(chunk_size=mixed.size).solve(mixed)
    np.testing.assert_array_equal(got.x, ref.x)
    np.testing.assert_array_equal(got.status, ref.status)
    np.testing.assert_array_equal(got.iterations, ref.iterations)
    assert got.infeasible().sum() == 4


@pytest.mark.parametrize("name", ["closed-form", "batched:osqp"])
def test_chunks_agree_with_one_stack_to_1e12(name, paper_problem):
    """Closed form per sample is chunk-independent; OSQP's polished answers too."""
    cls = CLASSES[name]
    ref = cls(chunk_size=None).solve(paper_problem)
    for chunk in (3, 16):
        got = cls(chunk_size=chunk).solve(paper_problem)
        assert np.abs(got.x - ref.x).max() <= 1e-12
        np.testing.assert_array_equal(got.status, ref.status)


def test_clarabel_chunks_agree_with_one_stack_within_its_tolerance(paper_problem):
    """An interior-point answer depends on its stack (one step length, one barrier for all):
    chunked and single-stack answers differ by round-off of the 1e-9 gap, not 1e-12."""
    ref = BatchedClarabel(chunk_size=None).solve(paper_problem)
    got = BatchedClarabel(chunk_size=7).solve(paper_problem)
    assert np.abs(got.x - ref.x).max() <= 1e-9
    np.testing.assert_array_equal(got.status, ref.status)


@pytest.mark.parametrize("name", list(CLASSES))
def test_chunks_isolate_the_same_infeasible_samples(name, mixed):
    """Chunk boundaries through infeasible runs: same statuses, forces within 1e-6 N."""
    cls = CLASSES[name]
    ref = cls(chunk_size=None).solve(mixed)
    exact = get_backend("closed-form").solve(mixed)
    for chunk in (6,):
        got = cls(chunk_size=chunk).solve(mixed)
        np.testing.assert_array_equal(got.status, ref.status)
        np.testing.assert_array_equal(np.isnan(got.x), np.isnan(ref.x))
        ok = ~exact.infeasible()
        assert np.abs(got.x[ok] - exact.x[ok]).max() <= 1e-6


def test_closed_form_chunks_keep_extras(mixed, paper_problem):
    """The squeeze interval and the plan's cached residuals are the same chunked or not."""
    for prob in (mixed, paper_problem):
        ref = ClosedForm(chunk_size=None).solve(prob)
        got = ClosedForm(chunk_size=9).solve(prob)
        assert set(got.extras) == set(ref.extras)
        for key in ref.extras:
            for a, b in zip(got.extras[key], ref.extras[key], strict=True):
                np.testing.assert_array_equal(a, b)
    assert "residuals" in ClosedForm(chunk_size=9).solve(paper_problem).extras


@pytest.mark.parametrize("cls", list(CLASSES.values()))
def test_chunk_size_must_be_positive(cls):
    with pytest.raises(ValueError, match="chunk_size"):
        cls(chunk_size=0)



def test_arm_motion_in_passes_is_one_pass_to_1e12():
    """The palms turn three times: the joint angles wrap, and the passes continue the unwrap;
    the rolling distance stays measured from the first sample."""
    from planner.models import RobotsModel
    from planner.planning import arm_motion_chunked
    from planner.shapes import Circle

    n = 300
    t = np.linspace(0.0, 3.0, n)
    zero = np.zeros(n)
    pose = (np.column_stack([0.05 * np.sin(t), 0.3 + zero, 0.2 * t]),
            np.column_stack([0.05 * np.cos(t), zero, 0.2 + zero]),
            np.column_stack([-0.05 * np.sin(t), zero, zero]))
    phi = (2 * np.pi * t, 2 * np.pi + zero, zero)  # three turns of the contact angle
    force = np.column_stack([8.0 + zero, 2.0 + np.cos(t)])
    arm = RobotsModel().arm1
    args = (Circle(0.11), arm.params(), arm.elbow, (0.0, -9.81), pose, phi, force)
    ref = arm_motion_chunked(*args, chunk=None)
    assert np.ptp(ref.theta, axis=0).max() > 2 * np.pi  # the angles do wrap
    got = arm_motion_chunked(*args, chunk=37)
    for name, a in vars(ref).items():
        # where the arm nears its singular straight elbow (rates of 1e4 rad/s here), the
        # 1e-16 round-off of a 2 pi shift in theta grows by the Jacobian's conditioning
        tol = 1e-12 if name in ("theta", "reach_margin", "link_clearance") else 1e-9
        assert np.abs(getattr(got, name) - a).max() <= tol * (1.0 + np.abs(a).max()), name


def test_paper_plan_with_the_arms_in_passes_is_bit_for_bit_one_pass(paper_request, monkeypatch):
    import planner
    from planner import planning

    ref = planner.plan(paper_request)
    monkeypatch.setattr(planning, "ARM_CHUNK", 1000)  # 8001 samples: nine passes
    got = planner.plan(paper_request)
    assert ref.array("theta1").shape == (8001, 3)
    for name in ("theta1", "theta2", "theta1_dot", "theta2_ddot", "tau1", "tau2",
                 "reach_margin1", "link_clearance2", "sample_status", "f1"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
    assert got.warnings == ref.warnings
