"""core.rotations against scipy.spatial.transform.Rotation (the independent reference).

scipy's quaternions are scalar-last and its "ZYX" (upper case: intrinsic) Euler sequence takes
``[yaw, pitch, roll]``; ours are scalar-first and ``[roll, pitch, yaw]``.  Attitudes are
compared sign-safely (the angle of a^-1 b), never element by element.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from core import rotations as rot

#: numpy's and libm's sin / atan2 may differ in the last bit (the arithmetic is the same)
ULP = 1e-15
angles = st.tuples(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))


def _scipy(euler_rpy) -> Rotation:
    r, p, y = euler_rpy
    return Rotation.from_euler("ZYX", [y, p, r])


def _to_scipy_quat(q):
    return np.asarray(q)[..., [1, 2, 3, 0]]


def _from_scipy_quat(q):
    return np.asarray(q)[..., [3, 0, 1, 2]]


def _random_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@given(angles)
@settings(max_examples=200, deadline=None)
def test_that_euler_to_quat_is_scipys_zyx_rotation(e):
    q = rot.euler_to_quat(np.array(e))
    ref = _scipy(e)
    assert (ref.inv() * Rotation.from_quat(_to_scipy_quat(q))).magnitude() < 1e-12
    np.testing.assert_allclose(rot.euler_to_quat_scalar(*e), q, rtol=0, atol=ULP)
    np.testing.assert_allclose(rot.euler_to_quat_nb(*e), q, rtol=0, atol=ULP)


@given(angles)
@settings(max_examples=200, deadline=None)
def test_that_euler_quaternion_and_matrix_round_trip(e):
    q = rot.euler_to_quat(np.array(e))
    np.testing.assert_allclose(np.linalg.norm(q), 1.0, atol=1e-12)
    assert rot.quat_angle_between(q, rot.euler_to_quat(rot.quat_to_euler(q))) < 1e-6
    assert rot.quat_angle_between(q, rot.matrix_to_quat(rot.quat_to_matrix(q))) < 1e-6
    np.testing.assert_allclose(rot.matrix_to_euler(rot.euler_to_matrix(np.array(e))), e,
                               atol=1e-9)


@given(angles)
@settings(max_examples=200, deadline=None)
def test_that_the_matrices_are_scipys(e):
    ref = _scipy(e).as_matrix()
    np.testing.assert_allclose(rot.euler_to_matrix(np.array(e)), ref, atol=1e-12)
    q = rot.euler_to_quat(np.array(e))
    np.testing.assert_allclose(rot.quat_to_matrix(q), ref, atol=1e-12)
    np.testing.assert_allclose(rot.quat_to_matrix_normalised(3.0 * q), ref, atol=1e-12)


def test_that_quat_to_euler_is_scipys_inverse_over_a_batch():
    rng = np.random.default_rng(1)
    q = _random_quats(rng, 500)
    e = rot.quat_to_euler(q)
    ref = Rotation.from_quat(_to_scipy_quat(q)).as_euler("ZYX")[:, ::-1]
    np.testing.assert_allclose(e, ref, atol=1e-9)
    for qi, ei in zip(q[:50], e[:50], strict=True):
        np.testing.assert_allclose(rot.quat_to_euler_scalar(*qi), ei, rtol=0, atol=ULP)
        np.testing.assert_allclose(rot.quat_to_euler_nb(*qi), ei, rtol=0, atol=ULP)


def test_that_matrix_to_quat_and_euler_invert_scipys_matrices():
    rng = np.random.default_rng(2)
    q = _random_quats(rng, 500)
    # include the branches of Shepperd's method: near 180 deg about each axis
    q = np.vstack([q, [[1e-4, 1, 0, 0], [1e-4, 0, 1, 0], [1e-4, 0, 0, 1], [1, 0, 0, 0]]])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    m = Rotation.from_quat(_to_scipy_quat(q)).as_matrix()
    got = rot.matrix_to_quat(m)
    assert (got[:, 0] >= 0).all()
    np.testing.assert_allclose(rot.quat_angle_between(got, q), 0.0, atol=1e-7)
    np.testing.assert_allclose(rot.matrix_to_euler(m), rot.quat_to_euler(q), atol=1e-9)


def test_that_quat_multiply_composes_as_scipy_does():
    rng = np.random.default_rng(3)
    a, b = _random_quats(rng, 200), _random_quats(rng, 200)
    ab = rot.quat_multiply(a, b)
    ref = Rotation.from_quat(_to_scipy_quat(a)) * Rotation.from_quat(_to_scipy_quat(b))
    np.testing.assert_allclose(rot.quat_angle_between(ab, _from_scipy_quat(ref.as_quat())),
                               0.0, atol=1e-7)
    inv = Rotation.from_quat(_to_scipy_quat(a)).inv()
    np.testing.assert_allclose(
        rot.quat_angle_between(rot.quat_conjugate(a), _from_scipy_quat(inv.as_quat())),
        0.0, atol=1e-7)


def test_that_the_angle_between_is_sign_safe_and_scipys_magnitude():
    rng = np.random.default_rng(4)
    a, b = _random_quats(rng, 200), _random_quats(rng, 200)
    ref = (Rotation.from_quat(_to_scipy_quat(a)).inv()
           * Rotation.from_quat(_to_scipy_quat(b))).magnitude()
    np.testing.assert_allclose(rot.quat_angle_between(a, b), ref, atol=1e-7)
    np.testing.assert_allclose(rot.quat_angle_between(a, -a), 0.0, atol=1e-7)


def test_that_the_attitude_error_is_the_body_rotation_vector_the_short_way():
    """2 x vector part of q^-1 q_d = 2 sin(angle/2) axis of scipy's body-frame error rotation;
    q_d and -q_d give the same error."""
    rng = np.random.default_rng(5)
    q, qd = _random_quats(rng, 300), _random_quats(rng, 300)
    err = rot.attitude_error(q, qd)
    body = (Rotation.from_quat(_to_scipy_quat(q)).inv()
            * Rotation.from_quat(_to_scipy_quat(qd))).as_rotvec()
    angle = np.linalg.norm(body, axis=1, keepdims=True)
    np.testing.assert_allclose(err, 2 * np.sin(angle / 2) * body / angle, atol=1e-9)
    np.testing.assert_array_equal(rot.attitude_error(q, -qd), err)
    for a, b, e in zip(q[:60], qd[:60], err[:60], strict=True):
        np.testing.assert_array_equal(rot.attitude_error_scalar(a.tolist(), b.tolist()), e)
        np.testing.assert_array_equal(rot.attitude_error_nb((a[0], a[1], a[2], a[3]),
                                                            (b[0], b[1], b[2], b[3])), e)


def test_that_a_demand_about_one_axis_at_level_gives_an_error_about_that_axis():
    level = rot.euler_to_quat(np.zeros(3))
    for axis in range(3):
        demand = np.zeros(3)
        demand[axis] = 0.2
        want = np.zeros(3)
        want[axis] = 2 * math.sin(0.1)
        np.testing.assert_allclose(rot.attitude_error(level, rot.euler_to_quat(demand)), want,
                                   atol=1e-15)


def test_that_the_thrust_attitude_points_body_up_along_the_thrust_with_the_heading():
    rng = np.random.default_rng(6)
    for _ in range(200):
        f = rng.normal(0, 3, 3) + [0, 0, -9]
        f[2] = min(f[2], -0.1)  # thrust upward: tilt < 90 deg, so the heading is yaw
        yaw = float(rng.uniform(-math.pi, math.pi))
        q = rot.thrust_attitude_scalar(*f, yaw)
        r = Rotation.from_quat(_to_scipy_quat(np.array(q)))
        # body -z (FRD up) along the thrust
        np.testing.assert_allclose(r.apply([0, 0, -1]), f / np.linalg.norm(f), atol=1e-12)
        assert rot.wrap_pi(r.as_euler("ZYX")[0] - yaw) == pytest.approx(0.0, abs=1e-9)
        assert rot.thrust_attitude_nb(f[0], f[1], f[2], yaw) == q
        tilt = math.acos(-f[2] / np.linalg.norm(f))
        assert rot.tilt_rad(q) == pytest.approx(tilt, abs=1e-9)


@given(angles, st.tuples(*(st.floats(-5, 5) for _ in range(3))))
@settings(max_examples=100, deadline=None)
def test_that_body_rates_and_euler_rates_round_trip_and_match_a_finite_difference(e, d):
    e, d = np.array(e), np.array(d)
    w = rot.euler_rates_to_body_rates(e, d)
    np.testing.assert_allclose(rot.body_rates_to_euler_rates(e, w), d, atol=1e-9 * (1 + 1 /
                               math.cos(e[1]) ** 2))
    # independent: the body rate of R(t) = R(e + d t) from scipy, R^T dR/dt = [w]x
    h = 1e-6
    r0, r1 = _scipy(e - d * h), _scipy(e + d * h)
    np.testing.assert_allclose((r0.inv() * r1).as_rotvec() / (2 * h), w, atol=1e-5)


def test_that_wrap_pi_wraps_into_minus_pi_to_pi():
    x = np.array([-7.0, -math.pi, 0.0, math.pi, 4.0, 100.0])
    got = rot.wrap_pi(x)
    assert ((got >= -math.pi) & (got < math.pi)).all()
    np.testing.assert_allclose(np.cos(got), np.cos(x), atol=1e-12)
    np.testing.assert_allclose(np.sin(got), np.sin(x), atol=1e-12)
    assert rot.wrap_pi_scalar(4.0) == pytest.approx(4.0 - 2 * math.pi)
    assert rot.wrap_pi_nb(4.0) == rot.wrap_pi_scalar(4.0)


def test_that_the_numpy_functions_broadcast_over_a_batch_like_one_at_a_time():
    rng = np.random.default_rng(7)
    e = rng.uniform(-1, 1, (4, 5, 3))
    q = rot.euler_to_quat(e)
    assert q.shape == (4, 5, 4)
    np.testing.assert_array_equal(q[2, 3], rot.euler_to_quat(e[2, 3]))
    assert rot.quat_to_matrix(q).shape == (4, 5, 3, 3)
    np.testing.assert_array_equal(rot.attitude_error(q, q[::-1])[1, 2],
                                  rot.attitude_error(q[1, 2], q[2, 2]))
