"""Pose buffer: interpolation, slerp, extrapolation errors, bounded memory."""
import math

import numpy as np
import pytest

from pedsem_ros.core.geometry import Pose2D
from pedsem_ros.core.pose_buffer import ExtrapolationError, PoseBuffer, PoseBufferError


def test_linear_interpolation_and_slerp():
    buf = PoseBuffer(max_duration=10.0, max_extrapolation=0.1)
    buf.add(1.0, Pose2D(0.0, 0.0, 0.0))
    buf.add(2.0, Pose2D(2.0, -4.0, math.pi / 2))
    p = buf.lookup_pose2d(1.25)
    assert (p.x, p.y, p.yaw) == pytest.approx((0.5, -1.0, math.pi / 8))
    # Within the tolerance the end pose is held; beyond it a clear error.
    assert buf.lookup_pose2d(2.05).x == pytest.approx(2.0)
    with pytest.raises(ExtrapolationError, match='spans'):
        buf.lookup(2.2)
    with pytest.raises(ExtrapolationError):
        buf.lookup(0.8)
    assert buf.can_lookup(1.95) and not buf.can_lookup(3.0)


def test_yaw_interpolates_across_pi():
    buf = PoseBuffer()
    buf.add(0.0, Pose2D(0, 0, math.radians(170)))
    buf.add(1.0, Pose2D(0, 0, math.radians(-170)))
    assert abs(abs(buf.lookup_pose2d(0.5).yaw) - math.pi) < 1e-9
    assert buf.lookup_pose2d(0.25).yaw == pytest.approx(math.radians(175))


def test_out_of_order_insert_and_vectorised_lookup():
    buf = PoseBuffer()
    for t in (0.0, 2.0, 1.0, 3.0):
        buf.add(t, Pose2D(t, 2 * t, 0.0))
    translations, rotations = buf.lookup_many(np.array([0.5, 1.5, 2.75]))
    np.testing.assert_allclose(translations[:, 0], [0.5, 1.5, 2.75])
    np.testing.assert_allclose(translations[:, 1], [1.0, 3.0, 5.5])
    with pytest.raises(PoseBufferError, match='duplicate'):
        buf.add(2.0, Pose2D())


def test_bounded_by_duration_and_size():
    buf = PoseBuffer(max_duration=1.0, max_size=50)
    for i in range(1000):
        buf.add(i * 0.01, Pose2D(i, 0, 0))
    assert len(buf) <= 101 and buf.newest == pytest.approx(9.99)
    assert buf.oldest >= 9.99 - 1.0 - 1e-9
    small = PoseBuffer(max_duration=100.0, max_size=50)
    for i in range(200):
        small.add(float(i), Pose2D())
    assert len(small) == 50
    with pytest.raises(PoseBufferError, match='older'):
        buf.add(1.0, Pose2D())
    with pytest.raises(ExtrapolationError, match='empty'):
        PoseBuffer().lookup(0.0)
