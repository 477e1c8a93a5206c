"""The exact (AD) Lie derivatives of Eq. (25) against finite differences; Phi conditioning."""

from __future__ import annotations

import numpy as np
import pytest
from ctrl_helpers import BRANCHES, random_task_point

from controller.control import DecouplingError, NonlinearController, Reference
from controller.task_space import TaskSpaceModel


@pytest.mark.parametrize("seed", range(5))
def test_eq25_lie_derivatives_match_finite_differences(system, seed):
    rng = np.random.default_rng(seed)
    zeta, zd, tau, c = random_task_point(rng)
    model = TaskSpaceModel(system, c, BRANCHES)
    Phi, L, z3, _y2, *_ = model.control_terms(zeta, zd, tau)

    def outs(z, v, u):
        _, _, z3_, y2_, *_ = model.control_terms(z, v, u)
        return np.r_[z3_, y2_]

    h = 1e-6
    # L_xi along xi = (zeta_dot, f + g tau, 0): central difference along the flow
    fd = (outs(zeta + h * zd, zd + h * z3, tau) - outs(zeta - h * zd, zd - h * z3, tau)) / (2 * h)
    np.testing.assert_allclose(L, fd, rtol=1e-5, atol=1e-5 * max(1.0, np.abs(fd).max()))
    # L_eta: derivative with respect to tau (outputs are affine in tau)
    Phi_fd = np.column_stack([(outs(zeta, zd, tau + e) - outs(zeta, zd, tau - e)) / 2
                              for e in np.eye(6)])
    np.testing.assert_allclose(Phi, Phi_fd, rtol=1e-8, atol=1e-8 * np.abs(Phi).max())


def test_eq26_28_closed_loop_is_linear_and_decoupled(system):
    """With u of Eq. (24), the model's y1''' = v1 and y2' = v2 (checked by finite differences)."""
    rng = np.random.default_rng(7)
    zeta, zd, tau, c = random_task_point(rng)
    model = TaskSpaceModel(system, c, BRANCHES)
    ctrl = NonlinearController(model, feedforward_phi=True)
    ref = Reference(zeta + 0.01, np.zeros(5), np.zeros(5), np.zeros(5), 5.0)
    out = ctrl(zeta, zd, tau, ref)
    h = 1e-6
    zn = lambda s: model.control_terms(zeta + s * zd, zd + s * out.z3, tau + s * out.u)
    p, m = zn(h), zn(-h)
    zddd = (p[2] - m[2]) / (2 * h)
    y2d = (p[3] - m[3]) / (2 * h)
    # Section 5: poles at -10, (s + 10)^3 = s^3 + 30 s^2 + 300 s + 1000, and s + 10
    k0, k1, k2, kf = 1000.0, 300.0, 30.0, 10.0
    v1 = k2 * (0 - out.z3) + k1 * (0 - zd) + k0 * (ref.zeta_d - zeta)
    v2 = kf * (ref.y2_d - out.y2)
    np.testing.assert_allclose(zddd, v1, rtol=1e-5, atol=1e-4)
    assert abs(y2d - v2) < 1e-4 * max(1, abs(v2))


def test_ill_conditioned_decoupling_is_a_clear_error(system):
    rng = np.random.default_rng(0)
    zeta, zd, tau, c = random_task_point(rng)
    ctrl = NonlinearController(TaskSpaceModel(system, c, BRANCHES), max_condition=1.0)
    ref = Reference(zeta, np.zeros(5), np.zeros(5), np.zeros(5), 5.0)
    with pytest.raises(DecouplingError, match="ill-conditioned"):
        ctrl(zeta, zd, tau, ref, t=0.5)


def test_out_of_reach_is_a_clear_error(system):
    model = TaskSpaceModel(system, np.zeros(2), BRANCHES)
    with pytest.raises(ValueError, match="out of reach"):
        model.terms(np.array([0.2, 1.5, 0.0, 0.2, 2.9]), np.zeros(5))
