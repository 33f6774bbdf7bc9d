"""Time-indexed pose buffers with interpolation: the small part of tf2 that pedsem_ros needs.

Two buffers, one behaviour:

* :class:`PoseBuffer` stores 3D poses (position and quaternion) and interpolates linearly in
  position and by slerp in rotation.
* :class:`PlanarPoseBuffer` stores planar poses ``(x, y, yaw)`` and interpolates yaw along the
  shortest arc. This is what odometry and localisation need on the ground plane, and it is
  several times cheaper.

Both keep their poses in preallocated numpy arrays sorted by stamp, and are bounded by the
history duration and by their capacity. An out-of-order stamp is inserted in place; a duplicate
stamp, or one older than the kept history, raises :class:`PoseBufferError`. A lookup more than
``max_extrapolation`` outside the stored span raises :class:`ExtrapolationError`; within that
tolerance the nearest end pose is held.
"""
from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .arrays import FloatArray, IntArray
from .geometry import Pose2D, Transform3D, normalize_quaternion, quaternion_slerp

__all__ = ['PoseBuffer', 'PlanarPoseBuffer', 'ExtrapolationError', 'PoseBufferError']


class PoseBufferError(ValueError):
    """Invalid use of a pose buffer (bad stamp, non-finite pose)."""


class ExtrapolationError(PoseBufferError):
    """The requested time lies outside the buffered span by more than the tolerance."""


class _StampedRows:
    """Sorted rows ``[stamp, values...]`` in a preallocated array (shared by both buffers).

    The live rows are ``_data[_start:_start + _n]``: dropping old poses only moves ``_start``,
    and the rows are moved back to the front only when the array's end is reached, so adding
    costs O(1) amortised.
    """

    _WIDTH = 1

    def __init__(self, max_duration: float, max_extrapolation: float, capacity: int) -> None:
        if not (max_duration > 0.0 and max_extrapolation >= 0.0 and int(capacity) >= 2):
            raise ValueError('max_duration > 0, max_extrapolation >= 0 and capacity >= 2 are required')
        self.max_duration = float(max_duration)
        self.max_extrapolation = float(max_extrapolation)
        self.capacity = int(capacity)
        self._data = np.zeros((2 * self.capacity, self._WIDTH))
        self._start = 0
        self._n = 0

    def __len__(self) -> int:
        return self._n

    @property
    def _rows(self) -> FloatArray:
        return self._data[self._start:self._start + self._n]

    @property
    def oldest(self) -> float | None:
        return float(self._data[self._start, 0]) if self._n else None

    @property
    def newest(self) -> float | None:
        return float(self._data[self._start + self._n - 1, 0]) if self._n else None

    def clear(self) -> None:
        self._start = self._n = 0

    def _insert(self, row: tuple[float, ...]) -> None:
        stamp = row[0]
        if not math.isfinite(stamp):
            raise PoseBufferError(f'non-finite stamp {stamp}')
        if not all(math.isfinite(v) for v in row[1:]):
            raise PoseBufferError(f'non-finite pose at t={stamp:.3f}')
        newest = self.newest
        if newest is not None and stamp <= newest:
            if stamp < newest - self.max_duration:
                raise PoseBufferError(f'stamp {stamp:.3f} is older than the kept history '
                                      f'(newest {newest:.3f}, {self.max_duration} s kept)')
            i = int(np.searchsorted(self._rows[:, 0], stamp))
            if self._rows[i, 0] == stamp:
                raise PoseBufferError(f'duplicate stamp {stamp:.9f}')
        if self._n == self.capacity:
            self._start += 1          # full: forget the oldest pose
            self._n -= 1
        if self._start + self._n == len(self._data):
            self._data[:self._n] = self._data[self._start:self._start + self._n].copy()
            self._start = 0
        end = self._start + self._n
        if newest is None or stamp > newest:
            self._data[end] = row
        else:
            at = self._start + int(np.searchsorted(self._rows[:, 0], stamp))
            self._data[at + 1:end + 1] = self._data[at:end].copy()
            self._data[at] = row
        self._n += 1
        # Drop poses older than the kept duration behind the newest one. In a steady stream
        # that is none or the oldest alone, which two comparisons decide without a search.
        data, start = self._data, self._start
        horizon = data[start + self._n - 1, 0] - self.max_duration
        if data[start, 0] < horizon:
            if self._n > 2 and data[start + 1, 0] >= horizon:
                drop = 1
            else:
                drop = min(int(np.searchsorted(self._rows[:, 0], horizon)), self._n - 1)
            self._start += drop
            self._n -= drop

    def can_lookup(self, stamp: float) -> bool:
        """True if a lookup at ``stamp`` (s) would succeed."""
        if not self._n:
            return False
        return bool(self._data[self._start, 0] - self.max_extrapolation <= stamp
                    <= self._data[self._start + self._n - 1, 0] + self.max_extrapolation)

    def _check(self, stamps: FloatArray) -> None:
        first, last = self.oldest, self.newest
        if first is None or last is None:
            raise ExtrapolationError('the pose buffer is empty')
        lo, hi = first - self.max_extrapolation, last + self.max_extrapolation
        bad = ~np.isfinite(stamps) | (stamps < lo) | (stamps > hi)
        if np.any(bad):
            raise ExtrapolationError(f'cannot look up t={float(stamps[bad][0]):.3f}: buffer spans '
                                     f'[{first:.3f}, {last:.3f}] (tolerance {self.max_extrapolation} s)')

    def _bracket(self, stamps: FloatArray) -> tuple[IntArray, IntArray, FloatArray]:
        """Row indices ``(lower, upper)`` into ``_rows`` and fractions in [0, 1] (checked stamps)."""
        n, times = self._n, self._rows[:, 0]
        if n == 1:
            zeros = np.zeros(len(stamps), dtype=np.int64)
            return zeros, zeros, np.zeros(len(stamps))
        clamped = np.clip(stamps, times[0], times[-1])
        upper = np.clip(np.searchsorted(times, clamped, side='left'), 1, n - 1)
        lower = upper - 1
        fraction = (clamped - times[lower]) / (times[upper] - times[lower])
        return lower, upper, fraction

    def _neighbours(self, stamp: float) -> tuple[list[float], list[float], float]:
        """The two rows around one (checked) stamp and the interpolation fraction."""
        rows = self._rows
        i = int(rows[:, 0].searchsorted(stamp))
        if i == 0 or self._n == 1:
            first = rows[0].tolist()
            return first, first, 0.0
        if i >= self._n:
            last = rows[-1].tolist()
            return last, last, 0.0
        a, b = rows[i - 1].tolist(), rows[i].tolist()
        return a, b, (stamp - a[0]) / (b[0] - a[0])


def _slerp_scalar(q0: list[float], q1: list[float], fraction: float) -> list[float]:
    """Shortest-arc slerp of two unit quaternions, for one lookup (plain floats, no numpy)."""
    dot = sum(a * b for a, b in zip(q0, q1))
    if dot < 0.0:
        q1, dot = [-v for v in q1], -dot
    if dot > 1.0 - 1e-12:
        w0, w1 = 1.0 - fraction, fraction
    else:
        theta = math.acos(min(dot, 1.0))
        sin_theta = math.sin(theta)
        w0, w1 = math.sin((1.0 - fraction) * theta) / sin_theta, math.sin(fraction * theta) / sin_theta
    q = [w0 * a + w1 * b for a, b in zip(q0, q1)]
    norm = math.sqrt(sum(v * v for v in q))
    return [v / norm for v in q]


class PoseBuffer(_StampedRows):
    """3D poses (``Transform3D`` or ``Pose2D``) with linear + slerp interpolation.

    Args:
        max_duration: seconds of history kept behind the newest pose.
        max_extrapolation: seconds a lookup may lie beyond either end (the end pose is held).
        capacity: poses kept at most, whatever their stamps.
    """

    _WIDTH = 8  # t, x, y, z, qx, qy, qz, qw

    def __init__(self, max_duration: float = 10.0, max_extrapolation: float = 0.05, capacity: int = 10000) -> None:
        super().__init__(max_duration, max_extrapolation, capacity)

    def add(self, stamp: float, pose: Transform3D | Pose2D) -> None:
        """Insert ``pose`` at ``stamp`` (s)."""
        if isinstance(pose, Pose2D):
            pose = Transform3D.from_pose2d(pose)
        self._insert((float(stamp), *pose.translation.tolist(), *pose.rotation.tolist()))

    def lookup(self, stamp: float) -> Transform3D:
        """Interpolated pose at ``stamp`` (s)."""
        if not self.can_lookup(stamp):
            self._check(np.array([stamp], dtype=np.float64))
        a, b, f = self._neighbours(stamp)
        translation = [a[k] + f * (b[k] - a[k]) for k in (1, 2, 3)]
        return Transform3D(np.array(translation), np.array(_slerp_scalar(a[4:8], b[4:8], f)))

    def lookup_pose2d(self, stamp: float) -> Pose2D:
        """Interpolated pose at ``stamp``, projected onto the ground plane."""
        return self.lookup(stamp).to_pose2d()

    def lookup_many(self, stamps: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Vectorised lookup: ``(n,)`` stamps -> translations ``(n, 3)`` and quaternions ``(n, 4)``."""
        times = np.asarray(stamps, dtype=np.float64).reshape(-1)
        self._check(times)
        lower, upper, fraction = self._bracket(times)
        d = self._rows
        t_out = d[lower, 1:4] + fraction[:, None] * (d[upper, 1:4] - d[lower, 1:4])
        r_out = quaternion_slerp(d[lower, 4:8], d[upper, 4:8], fraction)
        return t_out, normalize_quaternion(r_out)


class PlanarPoseBuffer(_StampedRows):
    """Planar poses ``(x, y, yaw)`` (for example ``base_link`` in ``odom``): linear in position,
    shortest arc in yaw. Same contract as :class:`PoseBuffer`, at a fraction of the cost."""

    _WIDTH = 4  # t, x, y, yaw

    def __init__(self, max_duration: float = 10.0, max_extrapolation: float = 0.05, capacity: int = 4096) -> None:
        super().__init__(max_duration, max_extrapolation, capacity)

    def add(self, stamp: float, pose: Pose2D) -> None:
        """Insert ``pose`` at ``stamp`` (s)."""
        self._insert((float(stamp), pose.x, pose.y, pose.yaw))

    def lookup(self, stamp: float) -> Pose2D:
        """Interpolated pose at ``stamp`` (s)."""
        if not self.can_lookup(stamp):
            self._check(np.array([stamp], dtype=np.float64))
        (_, x0, y0, a0), (_, x1, y1, a1), f = self._neighbours(stamp)
        return Pose2D(x0 + f * (x1 - x0), y0 + f * (y1 - y0), a0 + f * math.remainder(a1 - a0, 2.0 * math.pi))

    lookup_pose2d = lookup

    def lookup_many(self, stamps: npt.ArrayLike) -> FloatArray:
        """Vectorised lookup: ``(n,)`` stamps -> ``(n, 3)`` rows of ``x, y, yaw``."""
        times = np.asarray(stamps, dtype=np.float64).reshape(-1)
        self._check(times)
        lower, upper, fraction = self._bracket(times)
        d = self._rows
        xy = d[lower, 1:3] + fraction[:, None] * (d[upper, 1:3] - d[lower, 1:3])
        turn = np.remainder(d[upper, 3] - d[lower, 3] + np.pi, 2.0 * np.pi) - np.pi
        yaw = d[lower, 3] + fraction * turn
        yaw = np.pi - np.mod(np.pi - yaw, 2.0 * np.pi)
        return np.column_stack([xy, yaw])
