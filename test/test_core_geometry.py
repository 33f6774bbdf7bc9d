"""Angles, quaternions and poses: known answers and round trips."""
import math

import numpy as np
import pytest

from pedsem_ros.core.geometry import (
    Pose2D,
    Transform3D,
    angle_difference,
    matrix_to_quaternion,
    quaternion_multiply,
    quaternion_slerp,
    quaternion_to_matrix,
    quaternion_to_rpy,
    quaternion_to_yaw,
    rpy_to_quaternion,
    wrap_angle,
    yaw_to_quaternion,
)


def test_wrap_angle_of_one_float_is_the_arrays_bit_for_bit():
    """One Python float takes a path without numpy (the tracker wraps a yaw per odometry
    message): it must give exactly the bits of the array path."""
    rng = np.random.default_rng(11)
    angles = np.concatenate([rng.uniform(-50.0, 50.0, 20000), rng.uniform(-math.pi, math.pi, 20000),
                             [0.0, -0.0, math.pi, -math.pi, 2 * math.pi, -2 * math.pi, 1e-300, 7 * math.pi]])
    by_array = wrap_angle(angles)
    by_float = np.array([wrap_angle(float(a)) for a in angles])
    assert all(type(wrap_angle(float(a))) is float for a in angles[:10])
    np.testing.assert_array_equal(by_float.view(np.int64), by_array.view(np.int64))
    with np.errstate(invalid='ignore'):
        assert math.isnan(wrap_angle(math.inf)) and math.isnan(float(wrap_angle(np.array(math.inf))))


def test_wrap_angle_range_and_known_values():
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    values = wrap_angle(np.linspace(-20, 20, 1001))
    assert np.all(values > -math.pi) and np.all(values <= math.pi)
    # 1 deg and 359 deg are 2 deg apart
    assert abs(angle_difference(math.radians(1), math.radians(359))) == pytest.approx(math.radians(2))


def test_yaw_quaternion_round_trip():
    yaws = np.random.default_rng(0).uniform(-math.pi, math.pi, 100)
    np.testing.assert_allclose(quaternion_to_yaw(yaw_to_quaternion(yaws)), yaws, atol=1e-12)


def test_rpy_matches_rotation_matrix_product():
    rng = np.random.default_rng(1)
    for roll, pitch, yaw in rng.uniform(-1.2, 1.2, (20, 3)):
        rx = np.array([[1, 0, 0], [0, math.cos(roll), -math.sin(roll)], [0, math.sin(roll), math.cos(roll)]])
        ry = np.array([[math.cos(pitch), 0, math.sin(pitch)], [0, 1, 0], [-math.sin(pitch), 0, math.cos(pitch)]])
        rz = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
        q = rpy_to_quaternion(roll, pitch, yaw)
        np.testing.assert_allclose(quaternion_to_matrix(q), rz @ ry @ rx, atol=1e-12)
        np.testing.assert_allclose(quaternion_to_rpy(q), (roll, pitch, yaw), atol=1e-12)
        q_back = matrix_to_quaternion(rz @ ry @ rx)
        assert abs(abs(np.dot(q_back, q)) - 1.0) < 1e-12


def test_quaternion_multiply_composes_rotations():
    a = rpy_to_quaternion(0.3, -0.2, 1.0)
    b = rpy_to_quaternion(-0.5, 0.4, 2.0)
    np.testing.assert_allclose(quaternion_to_matrix(quaternion_multiply(a, b)),
                               quaternion_to_matrix(a) @ quaternion_to_matrix(b), atol=1e-12)


def test_slerp_constant_angular_speed():
    q0, q1 = yaw_to_quaternion(0.2), yaw_to_quaternion(1.4)
    for s in (0.0, 0.25, 0.5, 1.0):
        assert quaternion_to_yaw(quaternion_slerp(q0, q1, s)) == pytest.approx(0.2 + 1.2 * s)
    # Shortest arc through +-pi: 170 deg -> -170 deg passes 180 deg.
    mid = quaternion_slerp(yaw_to_quaternion(math.radians(170)), yaw_to_quaternion(math.radians(-170)), 0.5)
    assert abs(abs(quaternion_to_yaw(mid)) - math.pi) < 1e-9


def test_pose2d_algebra():
    a = Pose2D(1.0, 2.0, 0.5)
    b = Pose2D(-0.3, 0.7, -2.0)
    identity = a @ a.inverse()
    assert identity.distance_to(Pose2D()) < 1e-12 and abs(identity.yaw) < 1e-12
    np.testing.assert_allclose((a @ b).as_matrix(), a.as_matrix() @ b.as_matrix(), atol=1e-12)
    pts = np.random.default_rng(2).normal(size=(10, 2))
    np.testing.assert_allclose((a @ b).apply(pts), a.apply(b.apply(pts)), atol=1e-12)
    np.testing.assert_allclose(a.inverse().apply(a.apply(pts)), pts, atol=1e-12)
    assert Pose2D.from_matrix(a.as_matrix()) == pytest.approx(a)
    np.testing.assert_allclose(Pose2D(5, 5, math.pi / 2).rotate([[1.0, 0.0]]), [[0.0, 1.0]], atol=1e-12)


def test_transform3d_algebra_and_projection():
    t = Transform3D.from_xyz_rpy([1.0, 0.5, 0.9, 0.0, 0.05, 0.3])
    u = Transform3D.from_xyz_rpy([-2.0, 1.0, 0.0, 0.1, 0.0, -1.0])
    pts = np.random.default_rng(3).normal(size=(5, 3))
    np.testing.assert_allclose((t @ u).apply(pts), t.apply(u.apply(pts)), atol=1e-12)
    np.testing.assert_allclose(t.inverse().apply(t.apply(pts)), pts, atol=1e-12)
    p2 = Transform3D.from_pose2d(Pose2D(3.0, -1.0, 2.5)).to_pose2d()
    assert (p2.x, p2.y, p2.yaw) == pytest.approx((3.0, -1.0, 2.5))
    with pytest.raises(ValueError):
        Transform3D.from_xyz_rpy([1.0, 2.0])
