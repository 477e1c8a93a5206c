"""The experiment-model-error scenario (Section 5.2): Eq. (45) along the run, cones, seeds."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controller.plan_source import InProcessPlanSource
from controller.simulate import eq45_check, estimated_system, preset, run, true_system

SRC = InProcessPlanSource()  # the real planner


@pytest.fixture(scope="module")
def experiment_run():
    return run(replace(preset("experiment-model-error"), duration=1.5), SRC, progress=False)


def test_force_loop_drives_f_cc_to_its_set_point_despite_model_errors(experiment_run):
    """Section 3.2's force chain (pole -10) brings f_cc from the 3.2 N squeeze to f_cc^d =
    12 N under 10-20 % model errors, joint friction, a noisy sensor: |e_cc| (Eq. (39))
    after 1 s is bounded by the modelling terms of Eq. (45), far below its start.

    Replaces a check of Eq. (45) itself, which holds identically given Newton's law and
    Eqs. (20), (38) and so passed with the force loop switched off; this one fails then
    (see the next test)."""
    r = experiment_run
    true = true_system(r.scenario)
    est, errors = estimated_system(true, r.scenario, np.random.default_rng(r.scenario.seed))
    assert errors["object_mass"] != 0.0  # a real model error
    chk = eq45_check(r.traj, true, est)
    late = r.traj["t"] >= 1.0
    assert abs(chk["e_cc"][0]) > 8.0  # the start is far from the set-point
    assert np.max(np.abs(chk["e_cc"][late])) < 0.6
    assert np.max(np.abs(chk["e_1"][late])) < 0.6  # Eq. (40): the loop closes on f_1.e12


def test_with_the_force_loop_open_f_cc_stays_off(experiment_run):
    """Mutation check for the test above: force_pole = 0 (no force feedback) leaves f_cc
    near its initial squeeze; the criterion above fails."""
    r = run(replace(preset("experiment-model-error"), duration=1.2, force_pole=0.0), SRC, progress=False)
    late = r.traj["t"] >= 1.0
    assert np.max(np.abs(r.traj["f_cc_d"][late] - r.traj["f_cc"][late])) > 5.0


def test_experiment_contacts_stay_in_their_cones(experiment_run):
    m = experiment_run.metrics
    assert m["slip_events"] == 0 and m["separation_events"] == 0
    assert m["max_friction_angle_rad"] < np.arctan(0.5)


def test_experiment_is_reproducible_by_seed():
    sc = replace(preset("experiment-model-error"), duration=0.05, seed=5)
    a = run(sc, SRC, progress=False).traj
    b = run(sc, SRC, progress=False).traj
    c = run(replace(sc, seed=6), SRC, progress=False).traj
    np.testing.assert_array_equal(a["q"], b["q"])
    assert not np.array_equal(a["q"], c["q"])


def test_experiment_with_position_integral_meets_the_papers_bounds():
    """The paper's loop has no integral action, so 10-20 % parameter errors leave a steady
    error of about 0.03 x the acceleration error (k2 / k0): over the issue's +/- 1 cm and
    +/- 5 deg (reported, not hidden). With the optional integral term (not in the paper)
    the Figures 11-13 bounds hold."""
    m = run(replace(preset("experiment-model-error"), duration=3.0, position_integral=True), SRC,
            progress=False).metrics
    assert m["max_abs_error_after_1s_x_m"] < 0.01 and m["max_abs_error_after_1s_y_m"] < 0.01
    assert m["max_friction_angle1_after_1s_rad"] < np.radians(5.0)
    assert m["slip_events"] == 0 and m["separation_events"] == 0
