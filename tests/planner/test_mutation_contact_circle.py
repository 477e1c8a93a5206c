"""The circle's closed form, Figure 6 (planner/contact_circle.py), by hand and by differences.

Written against the mutants that survived `make mutate`.
"""

import numpy as np
import pytest

from planner.contact_circle import _branch, circle_closed_form, singular_resultant
from planner.grasp import critical_force, e12, friction_angles
from planner.plane import unit


def _inputs(t):
    """A resultant turning and growing, and a ramped f_cc^d, with exact derivatives."""
    fr = np.stack([1.5 * np.sin(t), 4.0 + t**2], -1)
    frd = np.stack([1.5 * np.cos(t), 2 * t], -1)
    frdd = np.stack([-1.5 * np.sin(t), 2 + 0 * t], -1)
    fc = (8.0 + 2 * t**3, 6 * t**2, 12 * t)
    return (fr, frd, frdd), fc


def test_figure6_forces_by_hand():
    """f_1 = f_r/2 + f_cc u, f_2 = f_r/2 - f_cc u, u = R(-90 deg) f_r/|f_r|."""
    fr = np.array([[3.0, 4.0]])
    z = np.zeros((1, 2))
    plan = circle_closed_form((fr, z, z), (np.array([10.0]), np.zeros(1), np.zeros(1)))
    u = np.array([0.8, -0.6])
    f1, f2 = 0.5 * fr[0] + 10 * u, 0.5 * fr[0] - 10 * u
    assert plan.force1[0] == pytest.approx(np.linalg.norm(f1))
    assert plan.force2[0] == pytest.approx(np.linalg.norm(f2))
    n1, n2 = unit(plan.phi1[0]), unit(plan.phi2[0])
    np.testing.assert_allclose(plan.force1[0] * n1, f1, atol=1e-12)
    np.testing.assert_allclose(plan.force2[0] * n2, f2, atol=1e-12)
    # on a circle P_i = -R n_i: e12 is perpendicular to f_r and f_cc = f_cc^d (Eqs. (33)-(34))
    e = e12(-n1, -n2)
    assert e @ fr[0] == pytest.approx(0.0, abs=1e-12)
    assert critical_force(f1, f2, e) == pytest.approx(10.0)
    assert (f1 @ e) == pytest.approx(-(f2 @ e))
    assert friction_angles(f1, n1) == pytest.approx(0.0, abs=1e-15)
    assert plan.exact.all() and plan.exact.dtype == bool
    # vanishing f_r: the palms face each other horizontally (u = (1, 0))
    rest = circle_closed_form((z, z, z), (np.array([5.0]), np.zeros(1), np.zeros(1)))
    np.testing.assert_allclose([rest.phi1[0], rest.phi2[0]], [0.0, np.pi], atol=1e-15)
    assert rest.force1[0] == pytest.approx(5.0) and rest.phi1_dot[0] == 0.0


def test_figure6_rates_against_finite_differences():
    t = np.linspace(-0.8, 0.8, 9)
    h = 1e-5
    plan = circle_closed_form(*_inputs(t))
    plus, minus = circle_closed_form(*_inputs(t + h)), circle_closed_form(*_inputs(t - h))
    for i in (1, 2):
        for value, rate in ((f"phi{i}", f"phi{i}_dot"), (f"phi{i}_dot", f"phi{i}_ddot")):
            fd = (getattr(plus, value) - getattr(minus, value)) / (2 * h)
            np.testing.assert_allclose(getattr(plan, rate), fd, atol=1e-6, err_msg=rate)
            assert np.abs(getattr(plan, rate)).max() > 1e-2
    for i in (1, 2):  # normal forces: |f_i| with f_i = f_r/2 +- f_cc u
        fr, fc = _inputs(t)[0][0], _inputs(t)[1][0]
        u = np.stack([fr[:, 1], -fr[:, 0]], -1) / np.linalg.norm(fr, axis=1)[:, None]
        f = 0.5 * fr + (1 if i == 1 else -1) * fc[:, None] * u
        np.testing.assert_allclose(getattr(plan, f"force{i}"), np.linalg.norm(f, axis=1))


def test_branch_keeps_phi1_near_zero_and_phi2_near_pi():
    phi1 = np.array([2 * np.pi + 0.1, 0.2 - 2 * np.pi, 0.3])  # wrapped samples
    phi2 = np.array([np.pi - 0.1 - 2 * np.pi, np.pi, np.pi + 0.1 + 4 * np.pi])
    p1, p2 = _branch(phi1, phi2)
    np.testing.assert_allclose(p1, [0.1, 0.2, 0.3], atol=1e-12)
    np.testing.assert_allclose(p2, [np.pi - 0.1, np.pi, np.pi + 0.1], atol=1e-12)
    q1, _ = _branch(np.array([-0.2 - 2 * np.pi]), np.array([3 * np.pi]))
    np.testing.assert_allclose(q1, [-0.2], atol=1e-12)
    # two turns off (Newton on a general shape is not bound to (-pi, pi]): whole turns only
    r1, r2 = _branch(np.array([4 * np.pi + 0.1, 4 * np.pi + 0.2]),
                     np.array([5 * np.pi + 0.1, 5 * np.pi + 0.2]))
    np.testing.assert_allclose(r1, [0.1, 0.2], atol=1e-12)
    np.testing.assert_allclose(r2, [np.pi + 0.1, np.pi + 0.2], atol=1e-12)


def test_singular_resultant_flags_vanishing_and_reversing_loads():
    fr = np.array([[0.0, 4.0], [0.0, 4.0], [0.0, 1e-10], [0.0, -1.0], [0.0, -1.0], [0.0, -1.0]])
    fc = np.full(6, 10.0)
    out = singular_resultant(fr, fc)
    # |f_r| < 1e-9 (1 + f_cc) at 2, and the turn of 180 deg between 2 and 3 flags both
    np.testing.assert_array_equal(out, [False, False, True, True, False, False])
    ang = np.deg2rad([0.0, 44.0, 88.0, 132.0])  # 44 deg steps stay below 45 deg
    turning = 5 * np.stack([np.cos(ang), np.sin(ang)], -1)
    assert not singular_resultant(turning, np.zeros(4)).any()
    ang = np.deg2rad([0.0, 46.0])
    assert singular_resultant(5 * np.stack([np.cos(ang), np.sin(ang)], -1), np.zeros(2)).all()
    # a vanishing sample after the first is flagged even where the load does not turn
    np.testing.assert_array_equal(
        singular_resultant(np.array([[0.0, 4.0], [0.0, 1e-10], [0.0, 4.0]]), np.zeros(3)),
        [False, True, False])
    assert not singular_resultant(np.array([[0.0, 2e-9]]), np.array([0.0])).any()
    assert singular_resultant(np.array([[0.0, 2e-9]]), np.array([2.0])).all()
