"""A time-indexed pose buffer with interpolation: the small part of tf2 that pedsem_ros needs.

Poses of one child frame in one parent frame (for example ``base_link`` in ``odom``) are stored
with their stamps. Looking a time up interpolates linearly in position and by slerp in rotation.
The buffer is bounded both by duration and by count. A time outside the stored span by more
than ``max_extrapolation`` raises :class:`ExtrapolationError`. Within that tolerance, the
nearest end pose is held.
"""
from __future__ import annotations

import bisect

import numpy as np

from .geometry import Pose2D, Transform3D, normalize_quaternion, quaternion_slerp

__all__ = ['PoseBuffer', 'ExtrapolationError', 'PoseBufferError']


class PoseBufferError(ValueError):
    """Invalid use of a pose buffer (bad stamp, non-finite pose)."""


class ExtrapolationError(PoseBufferError):
    """The requested time lies outside the buffered span by more than the tolerance."""


class PoseBuffer:
    """Bounded, sorted buffer of stamped 3D poses.

    Args:
        max_duration: seconds of history kept behind the newest pose.
        max_extrapolation: seconds a lookup may lie beyond either end (the end pose is held).
        max_size: hard cap on the number of poses, whatever their stamps.
    """

    def __init__(self, max_duration: float = 10.0, max_extrapolation: float = 0.05,
                 max_size: int = 10000) -> None:
        if max_duration <= 0 or max_extrapolation < 0 or max_size < 2:
            raise ValueError('max_duration > 0, max_extrapolation >= 0 and max_size >= 2 are required')
        self.max_duration = float(max_duration)
        self.max_extrapolation = float(max_extrapolation)
        self.max_size = int(max_size)
        self._stamps: list[float] = []
        self._translations: list[np.ndarray] = []
        self._rotations: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self._stamps)

    @property
    def oldest(self) -> float | None:
        return self._stamps[0] if self._stamps else None

    @property
    def newest(self) -> float | None:
        return self._stamps[-1] if self._stamps else None

    def clear(self) -> None:
        self._stamps.clear()
        self._translations.clear()
        self._rotations.clear()

    def add(self, stamp: float, pose: Transform3D | Pose2D) -> None:
        """Insert a pose at ``stamp`` (s). Out-of-order stamps are inserted in place; a stamp
        older than the kept history, or a duplicate stamp, raises :class:`PoseBufferError`."""
        stamp = float(stamp)
        if not np.isfinite(stamp):
            raise PoseBufferError(f'non-finite stamp {stamp}')
        if isinstance(pose, Pose2D):
            pose = Transform3D.from_pose2d(pose)
        if self._stamps and stamp < self._stamps[-1] - self.max_duration:
            raise PoseBufferError(f'stamp {stamp:.3f} is older than the kept history '
                                  f'(newest {self._stamps[-1]:.3f}, {self.max_duration} s kept)')
        index = bisect.bisect_left(self._stamps, stamp)
        if index < len(self._stamps) and self._stamps[index] == stamp:
            raise PoseBufferError(f'duplicate stamp {stamp:.9f}')
        self._stamps.insert(index, stamp)
        self._translations.insert(index, pose.translation.copy())
        self._rotations.insert(index, pose.rotation.copy())
        self._trim()

    def _trim(self) -> None:
        horizon = self._stamps[-1] - self.max_duration
        drop = bisect.bisect_left(self._stamps, horizon)
        drop = max(drop, len(self._stamps) - self.max_size)
        drop = min(drop, len(self._stamps) - 1)
        if drop > 0:
            del self._stamps[:drop]
            del self._translations[:drop]
            del self._rotations[:drop]

    def can_lookup(self, stamp: float) -> bool:
        """True if :meth:`lookup` would succeed for ``stamp``."""
        if not self._stamps:
            return False
        return (self._stamps[0] - self.max_extrapolation <= stamp
                <= self._stamps[-1] + self.max_extrapolation)

    def lookup(self, stamp: float) -> Transform3D:
        """Interpolated pose at ``stamp`` (s)."""
        translation, rotation = self.lookup_many(np.array([stamp], dtype=np.float64))
        return Transform3D(translation[0], rotation[0])

    def lookup_pose2d(self, stamp: float) -> Pose2D:
        """Interpolated pose at ``stamp``, projected onto the ground plane."""
        return self.lookup(stamp).to_pose2d()

    def lookup_many(self, stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised lookup: ``(n,)`` stamps -> translations ``(n, 3)`` and quaternions ``(n, 4)``."""
        stamps = np.asarray(stamps, dtype=np.float64).reshape(-1)
        if not self._stamps:
            raise ExtrapolationError('the pose buffer is empty')
        times = np.asarray(self._stamps)
        lo, hi = times[0] - self.max_extrapolation, times[-1] + self.max_extrapolation
        bad = ~np.isfinite(stamps) | (stamps < lo) | (stamps > hi)
        if np.any(bad):
            t = stamps[bad][0]
            raise ExtrapolationError(f'cannot look up t={t:.3f}: buffer spans [{times[0]:.3f}, {times[-1]:.3f}] '
                                     f'(tolerance {self.max_extrapolation} s)')
        translations = np.asarray(self._translations)
        rotations = np.asarray(self._rotations)
        clamped = np.clip(stamps, times[0], times[-1])
        upper = np.clip(np.searchsorted(times, clamped, side='left'), 1, len(times) - 1) if len(times) > 1 \
            else np.zeros(len(stamps), dtype=np.int64)
        if len(times) == 1:
            return np.repeat(translations, len(stamps), axis=0), np.repeat(rotations, len(stamps), axis=0)
        lower = upper - 1
        span = times[upper] - times[lower]
        fraction = (clamped - times[lower]) / span
        t_out = translations[lower] + fraction[:, None] * (translations[upper] - translations[lower])
        r_out = quaternion_slerp(rotations[lower], rotations[upper], fraction)
        return t_out, normalize_quaternion(r_out)
