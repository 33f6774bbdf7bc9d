"""Pose buffer: interpolation, slerp, extrapolation errors, bounded memory."""
import math

import numpy as np
import pytest

from pedsem_ros.core.geometry import Pose2D
from pedsem_ros.core.pose_buffer import ExtrapolationError, PlanarPoseBuffer, PoseBuffer, PoseBufferError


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
    buf = PoseBuffer(max_duration=1.0, capacity=50)
    for i in range(1000):
        buf.add(i * 0.01, Pose2D(i, 0, 0))
    assert len(buf) <= 101 and buf.newest == pytest.approx(9.99)
    assert buf.oldest >= 9.99 - 1.0 - 1e-9
    small = PoseBuffer(max_duration=100.0, capacity=50)
    for i in range(200):
        small.add(float(i), Pose2D())
    assert len(small) == 50
    with pytest.raises(PoseBufferError, match='older'):
        buf.add(1.0, Pose2D())
    with pytest.raises(ExtrapolationError, match='empty'):
        PoseBuffer().lookup(0.0)


def test_planar_buffer_matches_the_3d_buffer():
    rng = np.random.default_rng(4)
    ref = PoseBuffer(max_duration=3.0, max_extrapolation=0.05, capacity=100000)
    hist = PlanarPoseBuffer(max_duration=3.0, max_extrapolation=0.05, capacity=64)   # forces trimming
    stamps = np.cumsum(rng.uniform(0.01, 0.03, 400))
    order = np.arange(len(stamps))
    order[100:110] = order[100:110][::-1]               # a few out of order
    for i in order:
        pose = Pose2D(rng.normal(), rng.normal(), rng.uniform(-math.pi, math.pi))
        ref.add(stamps[i], pose)
        hist.add(stamps[i], pose)
    assert hist.newest == ref.newest
    for t in rng.uniform(hist.oldest, hist.newest + 0.04, 200):      # the reference keeps more history
        a, b = hist.lookup(t), ref.lookup_pose2d(t)
        assert (a.x, a.y) == pytest.approx((b.x, b.y), abs=1e-9)
        assert math.cos(a.yaw - b.yaw) == pytest.approx(1.0, abs=1e-6)     # slerp about z == shortest arc
    with pytest.raises(ExtrapolationError):
        hist.lookup(hist.newest + 0.1)
    with pytest.raises(PoseBufferError):
        hist.add(hist.newest, Pose2D())
    with pytest.raises(PoseBufferError):
        hist.add(hist.newest - 5.0, Pose2D())
    assert len(hist) <= 64 and hist.newest - hist.oldest <= 3.0 + 1e-9
    many = hist.lookup_many(np.array([hist.oldest, 0.5 * (hist.oldest + hist.newest), hist.newest]))
    for row, t in zip(many, (hist.oldest, 0.5 * (hist.oldest + hist.newest), hist.newest)):
        single = hist.lookup(t)
        assert row == pytest.approx((single.x, single.y, single.yaw), abs=1e-9)


def test_kept_poses_are_those_of_a_plain_sorted_list():
    """Against a reference: after every insert (steady stream, gaps, late poses) the buffer keeps
    the poses within ``max_duration`` of the newest (at least one), at most ``capacity``."""
    rng = np.random.default_rng(12)
    buf = PlanarPoseBuffer(max_duration=0.5, capacity=40)
    kept: list[float] = []
    t = 0.0
    for _ in range(3000):
        step = rng.choice([0.02, 0.02, 0.02, 1.3, -0.1])   # mostly steady; a gap; a late pose
        stamp = round(t + step + rng.uniform(0.0, 0.001), 6)
        if step > 0:
            t = stamp
        try:
            buf.add(stamp, Pose2D(stamp, 0.0, 0.0))
        except PoseBufferError:
            assert (kept and stamp < kept[-1] - 0.5) or stamp in kept
            continue
        if len(kept) == 40:
            kept.pop(0)
        kept = sorted(kept + [stamp])
        horizon = kept[-1] - 0.5
        while len(kept) > 1 and kept[0] < horizon:
            kept.pop(0)
        assert buf._rows[:, 0].tolist() == kept
