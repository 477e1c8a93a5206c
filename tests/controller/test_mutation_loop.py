"""The generic closed loop's controller (controller.loop) against references written here
(issue 8, item 7: survivors of the every-4th mutant sample).

The compiled loop is held to the generic one by tests/controller/test_fast_step.py; these
tests pin what only the generic path says.
"""

from __future__ import annotations

import numpy as np
import pytest
from ctrl_helpers import BRANCHES, random_task_point

from controller.arms import System
from controller.control import NonlinearController
from controller.errors import DecouplingError
from controller.loop import Observation, PaperController, ReferenceSample
from controller.task_space import TaskSpaceModel


def test_paper_controller_names_the_tick_of_an_ill_conditioned_phi():
    """The generic loop's DecouplingError carries the tick's time, as the compiled one's."""
    zeta, zd, tau, c = random_task_point(np.random.default_rng(41))
    system = System()
    ctrl = NonlinearController(TaskSpaceModel(system, c, BRANCHES), max_condition=1.0)
    z5 = np.zeros(5)
    ref = ReferenceSample(zeta, z5, z5, z5, 8.0, 0.0, np.zeros(3), np.zeros(3), np.zeros(3),
                          np.zeros(3))
    obs = Observation(0.125, zeta, zd, None, tau, ref, 1e-3, None)
    with pytest.raises(DecouplingError, match=r"at t = 0\.125 s") as err:
        PaperController(ctrl, system, tau)(obs)
    assert err.value.t == 0.125


def _unit_chord(zeta):
    """e12 of a disc held at palm angles phi_1, phi_2: P_i = r_O - R n_i, unit(P_2 - P_1)."""
    n1 = np.array([np.cos(zeta[3]), np.sin(zeta[3])])
    n2 = np.array([np.cos(zeta[4]), np.sin(zeta[4])])
    return (n1 - n2) / np.linalg.norm(n1 - n2)


@pytest.mark.parametrize("feedforward_phi", [True, False])
def test_paper_controller_feeds_eq38_and_its_rate_along_the_plan(feedforward_phi):
    """y2_d = f_cc^d + |s|/2 + s/2, s = (m (r_d'' - g) - w_f) . e12 at the measured palms
    (Eqs. (29), (38)); y2_d' is the finite difference of that along the plan (palm angles
    moving only with feedforward_phi); u is the law's for that reference; the torque held
    over the period is the midpoint of Eq. (21)'s integrator."""
    zeta, zd, tau, c = random_task_point(np.random.default_rng(42))
    system = System()
    ctrl = NonlinearController(TaskSpaceModel(system, c, BRANCHES))
    m, g = system.ball.mass, np.asarray(system.gravity)
    ref = ReferenceSample(zeta, np.r_[0.05, -0.02, 0.3, 0.9, -0.7], np.r_[0.4, 1.5, 0, 0, 0],
                          np.r_[2.0, -3.0, 0, 0, 0], 8.0, 1.5, np.array([-3.0, -0.8, 0.01]),
                          np.array([1.2, 0.4, 0.0]), np.zeros(3), np.zeros(3))
    measured = zeta + np.r_[0.001, -0.001, 0.01, 0.02, -0.01]
    obs = Observation(0.3, measured, zd, None, tau, ref, 1e-3, None)
    paper = PaperController(ctrl, system, tau, feedforward_phi=feedforward_phi)
    applied = paper(obs)

    def setpoint(s_t, palms):
        f_r = (m * (ref.zeta_ddot[:2] + s_t * ref.zeta_dddot[:2] - g)
               - (ref.wrench[:2] + s_t * ref.wrench_dot[:2]))
        s = f_r @ _unit_chord(palms)
        return ref.f_cc_d + s_t * ref.f_cc_d_dot + 0.5 * abs(s) + 0.5 * s, s

    y2_d, s = setpoint(0.0, measured)
    assert s > 1.0  # the branch of Eq. (38) where the rate has the e12 term
    assert paper.log["y2_d"] == pytest.approx(y2_d, abs=1e-12)
    h = 1e-6
    along = (lambda s_t: ref.zeta + s_t * ref.zeta_dot) if feedforward_phi else (
        lambda s_t: ref.zeta)
    y2_d_dot = (setpoint(h, along(h))[0] - setpoint(-h, along(-h))[0]) / (2 * h)
    from controller.control import Reference

    u = ctrl(measured, zd, tau, Reference(ref.zeta, ref.zeta_dot, ref.zeta_ddot,
                                          ref.zeta_dddot, y2_d, y2_d_dot)).u
    np.testing.assert_allclose(applied, tau + 0.5e-3 * u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(paper.tau, tau + 1e-3 * u, rtol=0, atol=1e-9)
    u_without = ctrl(measured, zd, tau, Reference(ref.zeta, ref.zeta_dot, ref.zeta_ddot,
                                                  ref.zeta_dddot, y2_d, 1.5)).u
    assert np.abs(u - u_without).max() > 1e-3  # the rate's e12 terms count


@pytest.mark.parametrize("hold", ["midpoint", "state"])
def test_torque_integrator_of_eq21_over_numpy_and_casadi(hold):
    """tau' = u over one period dt: next = tau + dt u; held = tau + dt u / 2 (midpoint) or
    tau (state); the compiled loop's symbols give the same numbers."""
    import casadi as ca

    tau, u, dt = np.array([0.5, -1.0, 2.0, 0.1, 0.0, -0.3]), np.arange(6.0) - 2.5, 1e-3
    paper = PaperController(None, None, tau, torque_hold=hold)
    held, nxt = paper.torques(tau, u, dt)
    np.testing.assert_allclose(nxt, tau + dt * u, rtol=0, atol=1e-15)
    np.testing.assert_allclose(held, tau + (0.5 * dt * u if hold == "midpoint" else 0.0),
                               rtol=0, atol=1e-15)
    T, U = ca.SX.sym("tau", 6), ca.SX.sym("u", 6)
    f = ca.Function("torques", [T, U], list(paper.torques(T, U, dt)))
    held_c, nxt_c = (np.asarray(x).ravel() for x in f(tau, u))
    np.testing.assert_allclose(held_c, held, rtol=0, atol=1e-15)
    np.testing.assert_allclose(nxt_c, nxt, rtol=0, atol=1e-15)
