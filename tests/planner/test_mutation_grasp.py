"""The grasp formulas (planner/grasp.py), plane helpers and support shapes, checked by hand.

Written against the mutants that survived `make mutate`: hand-derived values, finite
differences of every rate against its value, and the circle as a special case.
"""

import numpy as np
import pytest
from scipy.integrate import quad

from planner import grasp, plane
from planner.models import CircleShape, EllipseShape
from planner.shapes import Circle, Ellipse, shape_from_model

RNG = np.random.default_rng(2024)


def _fd(f, t, h=1e-6):
    return (f(t + h) - f(t - h)) / (2 * h)


# ------------------------------------------------------------------------- grasp.py


def test_e12_and_its_rate_against_a_hand_value_and_finite_differences():
    np.testing.assert_allclose(grasp.e12(np.array([1.0, 2.0]), np.array([4.0, 6.0])), [0.6, 0.8])

    def path(t):  # two moving points, each (..., 2)
        return (np.stack([np.cos(t), 0.3 * np.sin(2 * t)], -1),
                np.stack([2 + 0.5 * t, 1 - t**2], -1))

    def rates(t):
        return np.stack([-np.sin(t), 0.6 * np.cos(2 * t)], -1), np.stack([0.5 + 0 * t, -2 * t], -1)

    t = np.linspace(-1, 1, 7)
    p1, p2 = path(t)
    d1, d2 = rates(t)
    fd = _fd(lambda s: grasp.e12(*path(s)), t)
    np.testing.assert_allclose(grasp.e12_rate(p1, p2, d1, d2), fd, atol=1e-8)
    np.testing.assert_allclose(np.linalg.norm(grasp.e12(p1, p2), axis=-1), 1.0, atol=1e-15)
    for k in (0, 3):  # single vectors (2,) as well as stacks
        np.testing.assert_allclose(grasp.e12_rate(p1[k], p2[k], d1[k], d2[k]), fd[k], atol=1e-8)


def test_interaction_and_critical_force_by_hand():
    e = np.array([1.0, 0.0])
    f1, f2 = np.array([7.0, 3.0]), np.array([-4.0, 2.0])
    assert grasp.interaction_force(f1, f2, e) == 11.0  # Eq. (18): (7 - (-4))
    assert grasp.critical_force(f1, f2, e) == 4.0  # Eq. (19): min(7, 4)
    assert grasp.critical_force(np.array([3.0, 0.0]), f2, e) == 3.0  # the other branch
    e2 = np.array([0.6, 0.8])
    f1, f2 = np.array([[1.0, 2.0]]), np.array([[-3.0, -1.0]])
    np.testing.assert_allclose(grasp.interaction_force(f1, f2, e2), [0.6 * 4 + 0.8 * 3])
    np.testing.assert_allclose(grasp.critical_force(f1, f2, e2), [min(2.2, 2.6)])


def test_friction_angles_are_signed_counter_clockwise_and_cone_angles_unsigned():
    n = np.array([0.0, 1.0])
    f = np.array([[-1.0, 1.0], [1.0, 1.0], [0.0, 2.0], [-np.sqrt(3), 1.0]])
    np.testing.assert_allclose(grasp.friction_angles(f, n), [np.pi / 4, -np.pi / 4, 0, np.pi / 3])
    np.testing.assert_allclose(grasp.cone_angles(f, n), [np.pi / 4, np.pi / 4, 0, np.pi / 3])
    # 3D: the tangential part is everything off the normal
    n3 = np.array([0.0, 0.0, 1.0])
    f3 = np.array([[3.0, 4.0, 5.0], [0.0, 0.0, -1.0]])
    np.testing.assert_allclose(grasp.cone_angles(f3, n3), [np.pi / 4, np.pi], atol=1e-15)


def test_force_closure_holds_up_to_the_cone_edge_at_each_contact_separately():
    mu = 0.5
    edge = np.arctan(mu)
    e = np.array([1.0, 0.0])

    def n_at(a):  # a normal at angle a from e12
        return np.array([np.cos(a), np.sin(a)])

    inside, outside = 0.999 * edge, 1.001 * edge
    assert grasp.force_closure(e, n_at(inside), -n_at(-inside), mu)
    assert not grasp.force_closure(e, n_at(outside), -e, mu)  # contact 1 alone fails
    assert not grasp.force_closure(e, e, -n_at(outside), mu)  # contact 2 alone fails
    assert not grasp.force_closure(e, -e, e, mu)  # pushing apart
    assert grasp.force_closure(e, e, -e, 0.0)  # on the edge of a frictionless cone (<=)
    # a unit vector whose dot with itself rounds to 1 + 2.2e-16: the clip keeps acos finite
    a = 2.1231588472374674
    u = np.array([np.cos(a), np.sin(a)])
    assert np.einsum("i,i->", u, u) > 1.0
    assert grasp.force_closure(u, u, -u, 0.1)


def test_resultant_of_eq29_30_and_its_derivatives():
    m, inertia, g = 2.0, 0.3, np.array([0.0, -9.81])
    n = 3
    pose = [RNG.normal(size=(n, 3)) for _ in range(5)]
    wrench = [RNG.normal(size=(n, 3)) for _ in range(3)]
    (f, fd, fdd), (mr, mrd, mrdd) = grasp.resultant(m, inertia, g, pose, wrench)
    np.testing.assert_allclose(f, m * (pose[2][:, :2] - g) - wrench[0][:, :2])  # Eq. (29)
    np.testing.assert_allclose(fd, m * pose[3][:, :2] - wrench[1][:, :2])  # no gravity rate
    np.testing.assert_allclose(fdd, m * pose[4][:, :2] - wrench[2][:, :2])
    np.testing.assert_allclose(mr, inertia * pose[2][:, 2] - wrench[0][:, 2])  # Eq. (30)
    np.testing.assert_allclose(mrd, inertia * pose[3][:, 2] - wrench[1][:, 2])
    np.testing.assert_allclose(mrdd, inertia * pose[4][:, 2] - wrench[2][:, 2])
    np.testing.assert_allclose(grasp.resultant_force(m, [1.0, 2.0], g, [0.5, -1.0]),
                               [1.5, 2 * 11.81 + 1.0])


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_eq38_setpoint_rate_is_the_derivative_of_the_setpoint_on_each_side(sign):
    """d/dt of Eq. (38) by finite differences, on both sides of its kink s = 0."""
    def args(t):
        f_cc = 4.0 + 0.3 * t
        f_r = np.array([sign * (0.5 + 0.3 * np.sin(t)), 0.4 + t])  # 0 < |s| < 1
        a = 0.2 * t
        e = np.array([np.cos(a), np.sin(a)])
        return f_cc, f_r, e

    def rates(t):
        a = 0.2 * t
        return 0.3, np.array([sign * 0.3 * np.cos(t), 1.0]), 0.2 * np.array([-np.sin(a), np.cos(a)])

    for t in (-0.5, 0.1, 0.7):
        f_cc, f_r, e = args(t)
        s = f_r @ e
        assert 0 < abs(s) < 1
        expected = f_cc + (s if s > 0 else 0.0)
        assert grasp.f1_e12_setpoint(f_cc, f_r, e) == pytest.approx(expected, abs=1e-12)
        fdot, frd, ed = rates(t)
        rate = grasp.f1_e12_setpoint_rate(fdot, f_r, frd, e, ed)
        fd = _fd(lambda u: grasp.f1_e12_setpoint(*args(u)), t)
        assert rate == pytest.approx(fd, abs=1e-7)


# ------------------------------------------------------------------------- plane.py


def test_plane_helpers_by_hand():
    v = np.array([[3.0, 4.0], [1.0, -2.0]])
    np.testing.assert_array_equal(plane.perp(v), [[-4.0, 3.0], [2.0, 1.0]])
    assert plane.cross2(np.array([1.0, 2.0]), np.array([3.0, 5.0])) == -1.0
    np.testing.assert_allclose(plane.unit(np.array([0.0, np.pi / 2])), [[1, 0], [0, 1]], atol=1e-16)
    np.testing.assert_allclose(plane.rotate(np.array([2.0, 1.0]), np.pi / 2), [-1.0, 2.0])
    np.testing.assert_allclose(plane.rotate(v, np.array([np.pi, 0.3])),
                               [[-3.0, -4.0], [np.cos(0.3) + 2 * np.sin(0.3),
                                               np.sin(0.3) - 2 * np.cos(0.3)]], atol=1e-15)


def test_angle_with_rates_against_finite_differences():
    def v(t):
        return np.stack([2 + np.cos(t), np.sin(3 * t) + 0.5 * t], -1)

    def vd(t):
        return np.stack([-np.sin(t), 3 * np.cos(3 * t) + 0.5], -1)

    def vdd(t):
        return np.stack([-np.cos(t), -9 * np.sin(3 * t)], -1)

    t = np.linspace(-1, 1, 9)
    th, thd, thdd = plane.angle_with_rates(v(t), vd(t), vdd(t))
    np.testing.assert_allclose(th, np.arctan2(v(t)[:, 1], v(t)[:, 0]))
    np.testing.assert_allclose(thd, _fd(lambda s: plane.angle_with_rates(v(s), vd(s), vdd(s))[0], t),
                               atol=1e-8)
    np.testing.assert_allclose(thdd, _fd(lambda s: plane.angle_with_rates(v(s), vd(s), vdd(s))[1], t),
                               atol=1e-7)


# ------------------------------------------------------------------------ shapes.py


def test_ellipse_support_function_and_derivatives():
    shape = Ellipse(0.14, 0.08)
    psi = np.linspace(0.1, 6.2, 13)
    np.testing.assert_allclose(shape.h(0.0), 0.14)
    np.testing.assert_allclose(shape.h(np.pi / 2), 0.08)
    for k in (1, 2, 3):
        np.testing.assert_allclose(shape.h(psi, k), _fd(lambda p, k=k: shape.h(p, k - 1), psi),
                                   atol=1e-8, err_msg=f"order {k}")
    with pytest.raises(ValueError, match="order"):
        shape.h(psi, 4)
    # the boundary lies on the ellipse, with its outward normal at angle psi
    b = shape.boundary(psi)
    np.testing.assert_allclose((b[:, 0] / 0.14) ** 2 + (b[:, 1] / 0.08) ** 2, 1.0, atol=1e-12)
    grad = np.stack([b[:, 0] / 0.14**2, b[:, 1] / 0.08**2], -1)
    np.testing.assert_allclose(np.arctan2(grad[:, 1], grad[:, 0]) % (2 * np.pi), psi, atol=1e-12)
    np.testing.assert_allclose(shape.boundary_dpsi(psi), _fd(shape.boundary, psi), atol=1e-8)
    fine = np.linspace(0, 2 * np.pi, 4096, endpoint=False)
    assert shape.mean_radius == pytest.approx(np.mean(shape.h(fine)), rel=1e-9)


def test_circle_is_the_special_case_of_equal_axes():
    circle, ellipse = Circle(0.11), Ellipse(0.11, 0.11)
    psi = np.linspace(0, 6, 11)
    for k in range(3):
        np.testing.assert_allclose(circle.h(psi, k), ellipse.h(psi, k), atol=1e-15)
    np.testing.assert_allclose(circle.boundary(psi), 0.11 * plane.unit(psi), atol=1e-15)
    np.testing.assert_allclose(circle.boundary_dpsi(psi), 0.11 * plane.perp(plane.unit(psi)),
                               atol=1e-15)
    assert circle.mean_radius == pytest.approx(0.11)
    assert circle.rolling_terms(0.5) == (0.11, 0.0, 0.11 * 0.5)
    h, dh, integral = ellipse.rolling_terms(np.array([0.5]))
    np.testing.assert_allclose([h[0], dh[0], integral[0]], [0.11, 0.0, 0.055], atol=1e-14)


def test_ellipse_rolling_terms_against_quadrature():
    shape = Ellipse(0.14, 0.08)
    for chi in (-0.9, 0.3, 1.7):
        h, dh, integral = shape.rolling_terms(chi)
        assert h == pytest.approx(float(shape.h(np.pi + chi)), abs=1e-15)
        assert dh == pytest.approx(float(shape.h(np.pi + chi, 1)), abs=1e-15)
        ref = quad(lambda p: float(shape.h(p)), np.pi, np.pi + chi, epsabs=1e-14)[0]
        assert integral == pytest.approx(ref, abs=1e-13)
    a = shape.fourier
    psi = np.linspace(0, np.pi, 7)
    series = sum(a[k] * np.cos(2 * k * psi) for k in range(len(a)))
    np.testing.assert_allclose(series, shape.h(psi), atol=1e-14)
    with pytest.raises(ValueError, match="too elongated"):
        _ = Ellipse(0.5, 0.05).fourier


def test_shape_from_model_reads_the_request():
    assert shape_from_model(CircleShape(radius=0.2)) == Circle(0.2)
    assert shape_from_model(EllipseShape(semi_axes=(0.14, 0.08))) == Ellipse(0.14, 0.08)
