"""The compiled closed loop (controller.compiled_step) against the generic Python loop.

``run(..., fast=True)`` (the default) evaluates one compiled control step and one compiled
plant step per tick; ``fast=False`` is the loop of one Python call per part per tick that
came before it. Both must log the same run: every column to 1e-9 in its SI unit, the same
contact events, the same drift figures. A wrong formula in either path (the compiled law,
the RK4, the projection, the set-point of Eq. (38), a sensor or actuator out of order)
breaks the agreement. The C-compiled steps must equal CasADi's virtual machine.
"""

from __future__ import annotations

import copy
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from controller import compiled_step
from controller.arms import Ball, System
from controller.errors import DecouplingError
from controller.loop import run, setup
from controller.plan_source import InProcessPlanSource
from controller.plant import Plant
from controller.scenario import PAPER_REQUEST, from_dict, preset
from controller.task_space import TaskSpaceModel
from planner.shapes import Ellipse

SRC = InProcessPlanSource()
TOL = 1e-9  # per column, in the column's unit (m, rad, N, N m, s; the condition number: 1)


def _both(sc):
    return run(sc, SRC, progress=False, fast=False), run(sc, SRC, progress=False, fast=True)


def _assert_same(a, b):
    assert set(a.traj) == set(b.traj)
    for k in a.traj:
        x, y = np.asarray(a.traj[k], float), np.asarray(b.traj[k], float)
        assert x.shape == y.shape, k
        tol = TOL * max(1.0, float(np.max(np.abs(x)))) if k == "condition" else TOL
        np.testing.assert_allclose(y, x, rtol=0, atol=tol, err_msg=k)
    assert a.metrics["events"] == b.metrics["events"]
    for k in ("max_constraint_drift_m", "max_step_defect_before_projection_m"):
        assert b.metrics[k] == pytest.approx(a.metrics[k], abs=1e-14), k


def test_paper_scenario_fast_loop_logs_the_generic_run():
    a, b = _both(replace(preset("paper"), duration=0.1))
    _assert_same(a, b)
    assert np.ptp(b.traj["f_cc"]) > 0.1  # the squeeze is rising: not a trivial run
    assert not np.allclose(b.traj["tau"][0], b.traj["tau"][-1])


def test_every_sensor_actuator_and_wrench_feature_agrees():
    """Tactile (Table 1, noise), force sensor, backlash, friction and its compensation,
    DAC quantisation, model error, a time-varying external wrench, substeps, feed-forward
    of the palm rates, integral action: the generic loop's random draws in the same order."""
    n = 8001
    req = copy.deepcopy(PAPER_REQUEST)
    req["external_wrench"] = [[0.0, -0.5 * np.sin(2 * np.pi * k / n), 0.02 * k / n]
                              for k in range(n)]
    sc = from_dict({"base": "experiment-model-error", "request": req, "duration": 0.05,
                    "substeps": 2, "feedforward_phi": True, "position_integral": True,
                    "tactile_sensing": "table1", "backlash": 0.002})
    a, b = _both(sc)
    _assert_same(a, b)
    assert "zeta_estimated" in b.traj
    assert np.ptp(b.traj["wrench"][:, 1]) > 0  # the wrench does vary


def test_slip_events_replayed_as_the_generic_loop_records_them():
    W = 0.43 * 9.81
    a, b = _both(replace(preset("paper"), duration=0.05, initial_squeeze=W / 2, substeps=2))
    assert a.metrics["slip_events"] >= 1
    _assert_same(a, b)


def test_check_many_is_check_in_sequence():
    rng = np.random.default_rng(4)
    n = 400
    normal = rng.normal(2.0, 1.5, (n, 2))
    tangential = rng.normal(0.0, 1.0, (n, 2))
    d = rng.normal(0.0, 0.06, (n, 2))
    normal[50:60, 0] = 0.0  # f_n = 0: a slip of infinite ratio
    t = 1e-3 * np.arange(n)
    one, many = (Plant(System(), np.zeros(2)) for _ in range(2))
    for k in range(n):
        one._check(float(t[k]), normal[k], tangential[k], d[k], 0.075)
    many.check_many(t[:200], normal[:200], tangential[:200], d[:200], 0.075)
    many.check_many(t[200:], normal[200:], tangential[200:], d[200:], 0.075)  # across chunks
    assert [e.as_dict() for e in many.events.events] == [e.as_dict() for e in one.events.events]
    assert len(one.events.events) > 10


def test_plant_step_is_plant_advance():
    """The compiled period (RK4 substeps, projection, Coulomb friction, a wrench) against
    Plant.advance from the same moving state."""
    s = setup(replace(preset("paper"), duration=0.01), SRC)
    c = s.plant.c
    plant = Plant(s.true, c, coulomb=np.full(6, 0.05), eps=0.02,
                  wrench=np.array([0.1, -0.2, 0.01]))
    T = TaskSpaceModel(s.true, c, s.true.elbows).terms(
        s.ref.zeta[0], np.array([0.01, -0.02, 0.1, 0.2, -0.1]))
    tau = s.controller.tau + np.array([0.3, -0.2, 0.1, -0.4, 0.2, 0.05])
    S = 2
    IN, OUT = compiled_step.step_layouts(S)
    x = IN.pack(q=T.q, qd=T.q_dot, tau=tau, w=np.tile([0.1, -0.2, 0.01], 3 * S), p=plant.p,
                c=c, alpha=[0.0], coulomb=plant.coulomb, eps=[plant.eps], h=[1e-3 / S])
    out = np.asarray(compiled_step.step_model(None, S)(x)).ravel()
    q, qd, qdd, cs = plant.advance(0.0, T.q, T.q_dot, tau, 1e-3, S)
    np.testing.assert_allclose(OUT.get(out, "q"), q, rtol=0, atol=1e-14)
    np.testing.assert_allclose(OUT.get(out, "qd"), qd, rtol=0, atol=1e-12)
    acc = OUT.get(out, "acc")
    np.testing.assert_allclose(acc[:9], qdd, rtol=0, atol=1e-10)
    np.testing.assert_allclose(OUT.get(out, "normal")[:, 0], cs.normal, rtol=0, atol=1e-10)
    assert np.abs(qd - T.q_dot).max() > 1e-3  # it moved


def test_ill_conditioned_phi_raises_at_the_first_tick():
    sc = replace(preset("paper"), duration=0.01)
    s = setup(sc, SRC)
    s.controller.ctrl.max_condition = 10.0  # Phi's condition number is about 1e4
    with pytest.raises(DecouplingError, match="ill-conditioned"):
        compiled_step.run_loop(s, sc, progress=False)


def test_frobenius_bound_brackets_the_condition_number():
    """cond_2(Phi) <= |Phi|_F |Phi^-1|_F <= 6 cond_2(Phi): the per-tick guard is safe."""
    sc = replace(preset("paper"), duration=0.01)
    s = setup(sc, SRC)
    paper = s.controller
    ev = compiled_step.Evaluator(compiled_step.control_model(paper.ctrl, paper))
    CIN, COUT = compiled_step.CIN, compiled_step.COUT
    R = compiled_step.reference_rows(s, paper)
    rng = np.random.default_rng(2)
    for k in range(4):
        ev.x[:] = CIN.pack(q=s.state.q, qd=s.state.qd + rng.normal(0, 0.05, 9),
                           tau=paper.tau + rng.normal(0, 0.1, 6), integral=np.zeros(5),
                           zeta_m=np.zeros(5), use_zeta_m=[0], y2_meas=[0], use_y2_meas=[0],
                           c=paper.ctrl.model.c, **dict(zip(compiled_step.REF_KEYS, np.split(
                               R[k], np.cumsum([5, 5, 5, 5, 1, 2, 1, 3])))),
                           p=paper.ctrl.model.p, gains=paper.ctrl.gains(), dt=[1e-3])
        out = ev()
        cond = np.linalg.cond(COUT.get(out, "Phi"))
        bound = COUT.get(out, "cond_bound")[0]
        assert cond <= bound * (1 + 1e-12) and bound <= 6 * cond
        assert cond > 10


def test_stacked_contact_direction_is_the_pointwise_one():
    system = System(ball=Ball(radius=0.11, shape=Ellipse(0.13, 0.09)))
    m = TaskSpaceModel(system, np.zeros(2), system.elbows)
    rng = np.random.default_rng(1)
    z = rng.normal(0, 0.3, (7, 5)) + np.array([0, 0.3, 0, np.pi / 2, -np.pi / 2])
    zd = rng.normal(0, 0.5, (7, 5))
    e, ed = m.contact_direction(z, zd)
    for k in range(7):
        e1, ed1 = m.contact_direction(z[k], zd[k])
        np.testing.assert_allclose(e[k], e1, rtol=0, atol=1e-15)
        np.testing.assert_allclose(ed[k], ed1, rtol=0, atol=1e-14)


@pytest.mark.skipif(compiled_step.compiler() is None,
                    reason="no C compiler: .ci/run installs gcc; the VM path is tested above")
def test_compiled_c_equals_the_virtual_machine(tmp_path, monkeypatch):
    """jit() builds C from the function, caches it by its source and evaluates the same."""
    monkeypatch.setenv("ROLLING_CONTACTS_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 3)
    f = ca.Function("small_step", [x], [ca.vertcat(ca.sin(x[0]) * x[1], ca.sqrt(x[2]),
                                                   ca.if_else(x[0] > 0, x[1], -x[2]))])
    g = compiled_step.jit(f)
    assert compiled_step.cached(f).exists()
    for v in ([0.3, -2.0, 4.0], [-1.0, 0.5, 2.0]):
        a, b = compiled_step.Evaluator(f), compiled_step.Evaluator(g)
        a.x[:], b.x[:] = v, v
        np.testing.assert_array_equal(b(), a())
    # the paper's plant step, compiled (in the user's cache: built once), against the VM
    monkeypatch.delenv("ROLLING_CONTACTS_CACHE")
    s = setup(replace(preset("paper"), duration=0.01), SRC)
    p = compiled_step.step_model(None, 1)
    IN, _ = compiled_step.step_layouts(1)
    vm, c = compiled_step.Evaluator(p), compiled_step.Evaluator(compiled_step.jit(p))
    for e in (vm, c):
        e.x[:] = IN.pack(q=s.state.q, qd=s.state.qd, tau=s.controller.tau, w=np.zeros(9),
                         p=s.plant.p, c=s.plant.c, alpha=[0.0], coulomb=np.zeros(6),
                         eps=[0.01], h=[1e-3])
    np.testing.assert_allclose(c(), vm(), rtol=1e-14, atol=1e-14)
