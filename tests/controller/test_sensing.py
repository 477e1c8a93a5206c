"""The paper's sensing: Table 1 tactile sensors, and the object pose from encoders and contacts."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from ctrl_helpers import BRANCHES, planned_phis
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.arms import System
from controller.contact import palm_quantities
from controller.sensing import (
    TABLE1_TACTILE_GAIN,
    SensingError,
    TactileSensor,
    estimate_pose,
    table1_sensors,
)
from controller.task_space import TaskSpaceModel

SYSTEM = System()
MODEL = TaskSpaceModel(SYSTEM, np.zeros(2), BRANCHES)


def test_table1_sensor_quantises_to_its_gain_and_spans_a_palm():
    s1, s2 = table1_sensors()
    assert s1.resolution == TABLE1_TACTILE_GAIN[0] and s2.resolution == TABLE1_TACTILE_GAIN[1]
    lo, hi = s1.range
    assert lo == -0.15317 and hi - lo == pytest.approx(0.2086, abs=1e-4)
    d = np.linspace(-0.07, 0.05, 1001)
    r = np.array([s1.read(x) for x in d])
    assert np.max(np.abs(r - d)) <= s1.gain / 2 + 1e-15  # rounding to the nearest count
    assert np.all(np.diff(r) >= 0)
    k = (r - s1.offset) / s1.gain
    np.testing.assert_allclose(k, np.rint(k), atol=1e-6)  # whole counts
    assert s1.read(lo - 0.01) == lo and s1.read(hi + 0.01) == pytest.approx(hi)  # clipped
    assert s1.counts(s1.offset) == 0


def test_noise_adds_to_the_quantisation_error():
    """std of (reading - d) is sqrt(noise^2 + gain^2 / 12) for a contact anywhere on the palm."""
    rng = np.random.default_rng(0)
    s = TactileSensor(5.094e-5, -0.15317, noise=3e-4)
    d = rng.uniform(-0.05, 0.05, 20000)
    e = np.array([s.read(x, rng) for x in d]) - d
    assert abs(np.mean(e)) < 1e-5
    assert np.std(e) == pytest.approx(np.hypot(3e-4, s.gain / np.sqrt(12)), rel=0.03)
    assert s.read(0.01) == s.read(0.01)  # no rng: no noise


@pytest.mark.parametrize("kw, field", [({"gain": 0.0}, "gain"), ({"offset": np.nan}, "offset"),
                                       ({"bits": 0}, "bits"), ({"noise": -1.0}, "noise")])
def test_bad_sensor_parameters_are_refused(kw, field):
    args = {"gain": 5e-5, "offset": -0.15, **kw}
    with pytest.raises(SensingError, match=field):
        TactileSensor(**args)
    with pytest.raises(SensingError, match="no contact"):
        TactileSensor(5e-5, -0.15).read(np.nan)


def _grasp(zeta, c):
    """q of a grasp and its true contact coordinates d_i (Section 2.3)."""
    q = MODEL.terms(zeta, np.zeros(5)).q
    p = SYSTEM.vector()
    (_, _, _, d1), (_, _, _, d2) = palm_quantities(ca.DM(q), ca.DM(p), ca.DM(c))
    return q, np.array([float(d1), float(d2)])


@settings(max_examples=25, deadline=None)
@given(dx=st.floats(-0.05, 0.05), dy=st.floats(-0.02, 0.02), po=st.floats(-0.3, 0.3),
       dp=st.floats(-0.1, 0.1), c1=st.floats(-0.02, 0.02), c2=st.floats(-0.02, 0.02))
def test_pose_from_encoders_and_exact_contacts_is_the_true_pose(dx, dy, po, dp, c1, c2):
    """Exact readings: Section 2.3's geometry returns zeta and c to round-off."""
    ph1, ph2 = planned_phis()
    zeta = np.array([0.2 + dx, 0.3 + dy, po, ph1 + dp, ph2 - dp])
    c = SYSTEM.ball.radius * (zeta[3:5] - zeta[2]) + [c1, c2]  # d_i = c1, c2 on the palms
    MODEL.c = c
    q, d = _grasp(zeta, c)
    est = estimate_pose(q[:6], d, (SYSTEM.arm1, SYSTEM.arm2), SYSTEM.ball.radius, c)
    np.testing.assert_allclose(est.zeta, zeta, atol=1e-12)
    np.testing.assert_allclose(est.c, c, atol=1e-12)
    assert est.centre_mismatch < 1e-12


def test_pose_from_quantised_readings_errs_by_the_quantisation():
    """Table 1 sensors: the centre is off by at most half a count, on average over the palms."""
    ph1, ph2 = planned_phis()
    zeta = np.array([0.2, 0.3, 0.0, ph1, ph2])
    c = SYSTEM.ball.radius * (zeta[3:5] - zeta[2]) + [0.0123, -0.0071]
    MODEL.c = c
    q, d = _grasp(zeta, c)
    sensors = table1_sensors()
    read = np.array([s.read(x) for s, x in zip(sensors, d)])
    assert 1e-6 < np.max(np.abs(read - d)) <= max(TABLE1_TACTILE_GAIN) / 2
    est = estimate_pose(q[:6], read, (SYSTEM.arm1, SYSTEM.arm2), SYSTEM.ball.radius, c)
    assert np.linalg.norm(est.zeta[:2] - zeta[:2]) <= max(TABLE1_TACTILE_GAIN) / 2
    np.testing.assert_allclose(est.zeta[3:], zeta[3:], atol=1e-14)  # palm angles: encoders
    # a reading off by delta on one palm moves the centre by delta / 2 along that palm
    delta = 1e-3
    est2 = estimate_pose(q[:6], d + [delta, 0.0], (SYSTEM.arm1, SYSTEM.arm2),
                         SYSTEM.ball.radius, c)
    t1 = np.array([-np.sin(ph1), np.cos(ph1)])
    np.testing.assert_allclose(est2.zeta[:2] - zeta[:2], 0.5 * delta * t1, atol=1e-12)
    assert est2.centre_mismatch == pytest.approx(delta, rel=1e-9)


def test_backlash_offsets_the_encoders_by_half_the_play_on_the_torques_side():
    """Motor-side encoders read theta + (b / 2) sign(tau); the controller sees phi_i so."""
    from controller.sensors import Sensors
    from controller.simulate import simulate

    s = Sensors(np.random.default_rng(0), 0.11, backlash=2e-3)
    np.testing.assert_allclose(s.encoders(np.zeros(6), np.array([1, -1, 2, -3, 0.5, 1.0])),
                               [1e-3, -1e-3, 1e-3, -1e-3, 1e-3, 1e-3])
    res = simulate("paper", duration=0.01, backlash=2e-3)
    tr = res.traj
    # the torque the encoders see at tick k is the one commanded at tick k - 1
    off = tr["zeta_meas"][1:, 3:5] - tr["zeta"][1:, 3:5]
    tau = tr["tau_applied"][:-1]
    expect = 1e-3 * np.column_stack([np.sign(tau[:, :3]).sum(1), np.sign(tau[:, 3:]).sum(1)])
    np.testing.assert_allclose(off, expect, atol=1e-15)
    assert np.all(np.abs(off) > 0)


def test_tactile_estimate_uses_the_encoders_and_the_readings():
    """The paper scenario with exact readings on the rigid plant: the estimate is the truth;
    with Table 1's sensors it errs by at most half a count on the centre."""
    from controller.simulate import simulate

    exact = simulate("paper", duration=0.05, tactile_sensing="exact").traj
    np.testing.assert_allclose(exact["zeta_estimated"], exact["zeta"], atol=1e-12)
    t1 = simulate("paper", duration=0.05, tactile_sensing="table1").traj
    err = np.linalg.norm(t1["zeta_estimated"][:, :2] - t1["zeta"][:, :2], axis=1)
    assert 0 < err.max() <= max(TABLE1_TACTILE_GAIN) / 2 + 1e-12
