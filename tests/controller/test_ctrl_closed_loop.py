"""Short closed-loop runs: errors decay, f_cc is first order, events are detected, Eq. (45)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controller.plan_source import InProcessPlanSource
from controller.simulate import preset, run

SRC = InProcessPlanSource()  # the real planner


@pytest.fixture(scope="module")
def paper_run():
    return run(replace(preset("paper"), duration=1.5), SRC, progress=False)


def test_paper_errors_decay_and_no_events(paper_run):
    m = paper_run.metrics
    assert m["max_abs_error_after_1s_x_m"] < 1e-4
    assert m["max_abs_error_after_1s_y_m"] < 1e-4
    assert m["slip_events"] == 0 and m["separation_events"] == 0
    assert m["max_constraint_drift_m"] < 1e-9
    assert m["min_normal_force_n"] > 0


def test_section5_f_cc_first_order_time_constant(paper_run):
    """Force pole at -10: 63 % of the step toward f_cc^d in 0.1 s +/- 10 %."""
    assert abs(paper_run.metrics["f_cc_time_constant_s"] - 0.1) < 0.01


def test_friction_angles_small_after_1s(paper_run):
    assert paper_run.metrics["max_friction_angle_after_1s_rad"] < np.radians(0.5)


def test_half_weight_squeeze_slips_at_start():
    """The issue's suggested start (f_cc(0) = W/2) is outside the cone: a slip event at t = 0."""
    W = 0.43 * 9.81
    r = run(replace(preset("paper"), duration=0.05, initial_squeeze=W / 2), SRC, progress=False)
    slips = [e for e in r.metrics["events"] if e["kind"] == "slip"]
    assert {e["contact"] for e in slips} == {1, 2}
    assert all(e["t_start"] == 0.0 for e in slips)
    assert r.metrics["initial_friction_angles_rad"][0] > np.arctan(0.5)


def test_separation_detected_when_squeeze_reverses():
    """A negative squeeze (palms pulling) must be flagged as separation at both contacts."""
    r = run(replace(preset("paper"), duration=0.02, initial_squeeze=-1.0), SRC, progress=False)
    assert r.metrics["separation_events"] >= 1


def test_f_cc_time_constant_measured_from_above():
    """Squeezing harder than f_cc^d at the start (15 N vs 10 N): f_cc decays to its
    set-point with the same 0.1 s time constant (once reported as 0.000 s)."""
    r = run(replace(preset("paper"), duration=0.4, initial_squeeze=15.0), SRC, progress=False)
    assert r.traj["f_cc"][0] > 14.0
    assert abs(r.metrics["f_cc_time_constant_s"] - 0.1) < 0.01
