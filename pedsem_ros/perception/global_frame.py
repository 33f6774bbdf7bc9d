"""Tracked pedestrians from ``odom`` into ``map`` at their own timestamps (paper Section III-A).

The pose of ``base_link`` in ``map`` at time t is ``T_map_odom(t_loc) · T_odom_base(t)`` with
``T_map_odom(t_loc) = P_loc(t_loc) · T_odom_base(t_loc)^-1`` from the latest localisation fix
at or before t (docs/interfaces.md). Tracks already live in ``odom``, so a tracked-pedestrian
message at t only needs ``T_map_odom`` of that fix; odometry is needed at the fix stamps, to
turn the localisation pose into ``T_map_odom``, and is interpolated there
(:class:`pedsem_ros.core.pose_buffer.PoseBuffer`).

Holding and dropping. A message at t is released as soon as a fix at or after t has been
resolved (then the latest fix at or before t is final). Until then it is held, until "now" (the
newest stamp seen on any input) reaches t + ``max_hold_time``. The hold is counted from the
message's stamp, not from its arrival, so the result does not depend on how late the message
came (a detector in a helper process, a replay that publishes several messages at once). When
the hold expires, the message is released with the latest fix at or before t if that fix is at most
``max_localisation_age`` old (odometry bridges a short localisation drop-out); otherwise it is
dropped with a counted reason: ``no_localisation`` (no fix at or before t) or
``stale_localisation``. Messages are released in stamp order; a message older than one already
released is dropped (``out_of_order``); the hold queue holds at most ``max_pending`` messages
(``queue_full`` drops the oldest).

Localisation jumps. For each fix the *correction* is the difference between the localisation
pose and the pose dead-reckoned from the last trusted fix, ``T_map_odom(prev) · T_odom_base(t_loc)``.
A correction larger than ``jump_distance`` (m) or ``jump_angle`` (rad) makes the fix a jump
*candidate*; it is not used. While the candidate lasts, data goes to ``map`` with the last trusted
fix and odometry (as in a drop-out). If the localisation comes back in line with the trusted fix
within ``jump_confirm_time``, the jump was transient and is rejected (``jumps_rejected``). If the
candidate fixes agree with each other for ``jump_confirm_time``, the jump is accepted and starts a
new *epoch*. When a track that was last released in an earlier epoch appears in a later one, a *split*
message is released first: the track's last row of the old epoch with ``status = 2`` (ended).
The aggregator then completes the old part and starts a new track with the later rows, so no
completed track contains a streak across the map. Smaller corrections are applied as they come
(a step of at most the thresholds).

Pure numpy; no ROS imports.
"""
from __future__ import annotations

import bisect
import collections
import dataclasses
import math

import numpy as np

from pedsem_ros.core.geometry import Pose2D, wrap_angle
from pedsem_ros.core.pose_buffer import PlanarPoseBuffer, PoseBufferError

__all__ = ['GlobalFrameError', 'GlobalFrameTransformer', 'Released', 'LocalisationFix',
           'transform_track_rows', 'map_from_odom']

_ENDED = 2


class GlobalFrameError(ValueError):
    """An input the transformer rejects; ``reason`` is the counter name."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclasses.dataclass(frozen=True)
class LocalisationFix:
    """A resolved localisation fix: ``T_map_odom`` valid from ``stamp`` (s) on, and its epoch."""

    stamp: float
    map_from_odom: Pose2D
    epoch: int
    correction_distance: float
    correction_angle: float


@dataclasses.dataclass
class Released:
    """A message ready for ``map``.

    Attributes:
        stamp: the message stamp, s.
        rows: tracked-pedestrian rows in ``map``.
        kind: ``'data'`` (a transformed input message) or ``'split'`` (status-2 rows that end
            tracks across a localisation jump; released before the data message that caused it).
        epoch: the localisation epoch used.
        fix_age: ``stamp`` minus the stamp of the fix used, s.
        map_from_odom: the ``T_map_odom`` the rows were transformed with.
    """

    stamp: float
    rows: np.ndarray
    kind: str
    epoch: int
    fix_age: float
    map_from_odom: Pose2D | None = None


def map_from_odom(loc_pose: Pose2D, odom_pose: Pose2D) -> Pose2D:
    """``T_map_odom = P_loc · T_odom_base^-1`` from the two poses of ``base_link`` at one time."""
    return loc_pose @ odom_pose.inverse()


def transform_track_rows(rows: np.ndarray, transform: Pose2D) -> np.ndarray:
    """Move tracked-pedestrian rows by a rigid transform (``odom`` -> ``map``).

    Positions are rotated and translated; velocities rotated; the position and the velocity
    covariance blocks become ``R C R^T``. Every other field is copied. Returns a new array.
    """
    out = rows.copy()
    if not len(rows):
        return out
    c, s = math.cos(transform.yaw), math.sin(transform.yaw)
    x, y = rows['x'].astype(np.float64), rows['y'].astype(np.float64)
    out['x'] = transform.x + c * x - s * y
    out['y'] = transform.y + s * x + c * y
    vx, vy = rows['vx'].astype(np.float64), rows['vy'].astype(np.float64)
    out['vx'] = c * vx - s * vy
    out['vy'] = s * vx + c * vy
    for a, b, d in (('cov_xx', 'cov_xy', 'cov_yy'), ('cov_vxvx', 'cov_vxvy', 'cov_vyvy')):
        if a not in (rows.dtype.names or ()):
            continue
        sxx, sxy, syy = (rows[k].astype(np.float64) for k in (a, b, d))
        # R C R^T for R = [[c, -s], [s, c]]
        out[a] = c * c * sxx - 2.0 * c * s * sxy + s * s * syy
        out[b] = c * s * (sxx - syy) + (c * c - s * s) * sxy
        out[d] = s * s * sxx + 2.0 * c * s * sxy + c * c * syy
    return out


@dataclasses.dataclass
class _Held:
    stamp: float
    rows: np.ndarray


class GlobalFrameTransformer:
    """Odometry + localisation -> ``T_map_odom``; held tracked messages -> ``map``.

    Args:
        max_hold_time: longest a tracked message waits for localisation, s of data time after its stamp.
        max_localisation_age: oldest fix (relative to the message) still used when the hold
            expires, s.
        jump_distance: a localisation correction larger than this starts a new epoch, m.
        jump_angle: a correction in yaw larger than this starts a new epoch, rad.
        jump_confirm_time: a jump is accepted only after its fixes have agreed for this long, s;
            a jump that snaps back sooner is rejected (0: accept every jump at once).
        odom_buffer_duration: seconds of odometry kept.
        odom_max_extrapolation: how far a fix stamp may lie beyond the odometry, s.
        max_pending: held messages at most.
        max_fix_history: resolved fixes kept.
        track_memory: a track unseen for this long is forgotten by the split logic, s.
    """

    def __init__(self, *, max_hold_time: float = 1.0, max_localisation_age: float = 4.0,
                 jump_distance: float = 0.5, jump_angle: float = 0.05, jump_confirm_time: float = 3.0,
                 odom_buffer_duration: float = 10.0, odom_max_extrapolation: float = 0.05,
                 max_pending: int = 200, max_fix_history: int = 200, track_memory: float = 30.0) -> None:
        self.max_hold_time = max_hold_time
        self.max_localisation_age = max_localisation_age
        self.jump_distance = jump_distance
        self.jump_angle = jump_angle
        self.jump_confirm_time = jump_confirm_time
        self.odom_buffer_duration = odom_buffer_duration
        self.odom_max_extrapolation = odom_max_extrapolation
        self.max_pending = max_pending
        self.max_fix_history = max_fix_history
        self.track_memory = track_memory
        for name in ('max_hold_time', 'max_localisation_age', 'jump_distance', 'jump_angle',
                     'odom_buffer_duration', 'track_memory'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be a positive finite number, got {value!r}')
        if not (math.isfinite(jump_confirm_time) and jump_confirm_time >= 0.0):
            raise ValueError(f'jump_confirm_time must be >= 0, got {jump_confirm_time!r}')
        if odom_max_extrapolation < 0.0 or int(max_pending) < 1 or int(max_fix_history) < 1:
            raise ValueError('odom_max_extrapolation >= 0, max_pending >= 1, max_fix_history >= 1 required')
        self.odometry = PlanarPoseBuffer(max_duration=odom_buffer_duration,
                                          max_extrapolation=odom_max_extrapolation,
                                          capacity=max(64, int(odom_buffer_duration * 200)))
        self._fix_stamps: list[float] = []
        self._fixes: list[LocalisationFix] = []
        self._candidate: list[tuple[float, Pose2D]] = []        # jump candidate fixes (stamp, T_map_odom)
        self._candidate_correction: tuple[float, float] = (0.0, 0.0)
        self._pending_fixes: collections.deque[tuple[float, Pose2D, float]] = collections.deque()
        self._held: collections.deque[_Held] = collections.deque()
        self._epoch = 0
        self._last_released: float | None = None
        self._last_fix_input: float | None = None
        self.now_: float = -math.inf
        # track id -> (epoch, rows released last, the track's index in them (status 1 or 0), stamp).
        # Released rows are never changed, so they are kept, not copied per track.
        # Oldest release first (releases come in stamp order), so forgetting pops from the front.
        self._track_last: collections.OrderedDict[int, tuple[int, np.ndarray, int, float]] = collections.OrderedDict()
        #: counters: dropped_<reason>, jumps, released, released_stale (dead-reckoned), splits ...
        self.counts: collections.Counter = collections.Counter()

    # ------------------------------------------------------------------ inputs
    @property
    def epoch(self) -> int:
        """Number of localisation jumps detected so far."""
        return self._epoch

    @property
    def latest_fix(self) -> LocalisationFix | None:
        return self._fixes[-1] if self._fixes else None

    def _advance(self, stamp: float) -> None:
        if stamp > self.now_:
            self.now_ = stamp

    @staticmethod
    def _check_pose(stamp: float, pose: Pose2D, what: str) -> None:
        if not (math.isfinite(stamp) and math.isfinite(pose.x) and math.isfinite(pose.y)
                and math.isfinite(pose.yaw)):
            raise GlobalFrameError('non_finite', f'{what} at {stamp!r} is not finite: {pose}')

    def add_odometry(self, stamp: float, pose: Pose2D) -> None:
        """Pose of ``base_link`` in ``odom`` at ``stamp`` (s)."""
        stamp = float(stamp)
        self._check_pose(stamp, pose, 'odometry')
        try:
            self.odometry.add(stamp, pose)
        except PoseBufferError as err:
            raise GlobalFrameError('odometry_out_of_order', f'odometry rejected: {err}') from err
        self._advance(stamp)

    def add_localisation(self, stamp: float, pose: Pose2D) -> None:
        """Pose of ``base_link`` in ``map`` at ``stamp`` (s), from the localisation."""
        stamp = float(stamp)
        self._check_pose(stamp, pose, 'localisation')
        if self._last_fix_input is not None and stamp <= self._last_fix_input:
            raise GlobalFrameError('localisation_out_of_order',
                                   f'localisation at {stamp:.3f} s is not newer than {self._last_fix_input:.3f} s')
        self._last_fix_input = stamp
        self._pending_fixes.append((stamp, pose, self.now_))
        self._advance(stamp)

    def add_tracks(self, stamp: float, rows: np.ndarray) -> None:
        """Hold one tracked-pedestrian message (rows in ``odom``) until it can go to ``map``."""
        stamp = float(stamp)
        if not math.isfinite(stamp):
            raise GlobalFrameError('bad_stamp', f'tracked message stamp is not finite: {stamp!r}')
        if self._last_released is not None and stamp < self._last_released:
            raise GlobalFrameError('out_of_order', f'tracked message at {stamp:.3f} s is older than one '
                                                   f'already released ({self._last_released:.3f} s)')
        if self._held and stamp < self._held[-1].stamp:
            raise GlobalFrameError('out_of_order', f'tracked message at {stamp:.3f} s is older than the '
                                                   f'previous one ({self._held[-1].stamp:.3f} s)')
        self._advance(stamp)
        self._held.append(_Held(stamp, rows))
        while len(self._held) > int(self.max_pending):
            self._held.popleft()
            self.counts['dropped_queue_full'] += 1

    # ------------------------------------------------------------------ fixes
    def _resolve_fixes(self) -> None:
        """Turn pending localisation poses into ``T_map_odom`` once odometry covers their stamps."""
        while self._pending_fixes:
            stamp, pose, _ = self._pending_fixes[0]
            newest, oldest = self.odometry.newest, self.odometry.oldest
            if newest is None or stamp > newest + self.odom_max_extrapolation:
                # odometry has not reached the fix yet; give up when it is far too late
                if self.now_ - stamp > self.max_hold_time:
                    self._pending_fixes.popleft()
                    self.counts['localisation_without_odometry'] += 1
                    continue
                return
            self._pending_fixes.popleft()
            if stamp < oldest - self.odom_max_extrapolation:
                self.counts['localisation_too_old'] += 1
                continue
            odom_pose = self.odometry.lookup_pose2d(stamp)
            self._classify_fix(stamp, pose, odom_pose)

    @staticmethod
    def _correction(map_from_odom_ref: Pose2D, pose: Pose2D, odom_pose: Pose2D) -> tuple[float, float]:
        """Distance (m) and |yaw| (rad) between a fix and the pose dead-reckoned from a reference."""
        dead_reckoned = map_from_odom_ref @ odom_pose
        return (math.hypot(pose.x - dead_reckoned.x, pose.y - dead_reckoned.y),
                abs(float(wrap_angle(pose.yaw - dead_reckoned.yaw))))

    def _is_jump(self, correction: tuple[float, float]) -> bool:
        return correction[0] > self.jump_distance or correction[1] > self.jump_angle

    def _trust(self, stamp: float, t_map_odom: Pose2D, correction: tuple[float, float]) -> None:
        self._fixes.append(LocalisationFix(stamp, t_map_odom, self._epoch, *correction))
        self._fix_stamps.append(stamp)
        if len(self._fixes) > int(self.max_fix_history):
            del self._fixes[0]
            del self._fix_stamps[0]

    def _classify_fix(self, stamp: float, pose: Pose2D, odom_pose: Pose2D) -> None:
        """Trust a fix, or hold it as a jump candidate until the jump has persisted.

        A fix consistent with the last trusted one (correction within the jump thresholds) is
        trusted. Otherwise it starts (or continues) a *candidate*: candidate fixes are not used;
        the data meanwhile goes to ``map`` with the last trusted fix and odometry. Candidate fixes
        consistent with each other for ``jump_confirm_time`` are accepted as a new epoch; a fix
        back in line with the trusted one before that rejects the candidate (a transient jump).
        """
        self.counts['fixes_resolved'] += 1
        t_map_odom = map_from_odom(pose, odom_pose)
        trusted = self.latest_fix
        if trusted is None:
            self._trust(stamp, t_map_odom, (0.0, 0.0))
            return
        to_trusted = self._correction(trusted.map_from_odom, pose, odom_pose)
        if not self._is_jump(to_trusted):
            if self._candidate:
                self.counts['jumps_rejected'] += 1
                self._candidate = []
            self._trust(stamp, t_map_odom, to_trusted)
            return
        if self._candidate and not self._is_jump(self._correction(self._candidate[-1][1], pose, odom_pose)):
            self._candidate.append((stamp, t_map_odom))
        else:
            if self._candidate:
                self.counts['jumps_rejected'] += 1
            self._candidate = [(stamp, t_map_odom)]
            self._candidate_correction = to_trusted
        if stamp - self._candidate[0][0] >= self.jump_confirm_time:
            self._epoch += 1
            self.counts['jumps'] += 1
            for c_stamp, c_t in self._candidate:
                self._trust(c_stamp, c_t, self._candidate_correction)
            self._candidate = []

    def _fix_at(self, stamp: float) -> LocalisationFix | None:
        i = bisect.bisect_right(self._fix_stamps, stamp) - 1
        return self._fixes[i] if i >= 0 else None

    # ------------------------------------------------------------------ output
    def process(self, force: bool = False) -> list[Released]:
        """Release every held message that can go to ``map`` now (in stamp order).

        Args:
            force: treat every held message as expired (end of data, idle input).
        """
        self._resolve_fixes()
        out: list[Released] = []
        newest_fix = self._fix_stamps[-1] if self._fix_stamps else -math.inf
        while self._held:
            held = self._held[0]
            expired = force or (self.now_ - held.stamp >= self.max_hold_time)
            decided = newest_fix >= held.stamp      # the latest fix at or before the stamp is final
            if not (decided or expired):
                break
            fix = self._fix_at(held.stamp)
            if fix is None:
                self._drop('no_localisation')
                continue
            if held.stamp - fix.stamp > self.max_localisation_age:
                self._drop('stale_localisation')
                continue
            if not decided:
                self.counts['released_dead_reckoned'] += 1
            self._held.popleft()
            out.extend(self._release(held, fix))
        self._forget_old_tracks()
        return out

    def _drop(self, reason: str) -> None:
        self._held.popleft()
        self.counts[f'dropped_{reason}'] += 1

    def _release(self, held: _Held, fix: LocalisationFix) -> list[Released]:
        rows = transform_track_rows(held.rows, fix.map_from_odom)
        self._last_released = held.stamp
        out: list[Released] = []
        split_rows = []
        statuses = rows['status'].tolist()
        for i, tid in enumerate(rows['track_id'].tolist()):
            last = self._track_last.get(tid)
            if last is not None and last[0] < fix.epoch:
                ended = last[1][last[2]].copy()
                ended['status'] = _ENDED
                split_rows.append(ended)
                self.counts['splits'] += 1
            if statuses[i] == _ENDED:
                self._track_last.pop(tid, None)
            else:
                self._track_last[tid] = (fix.epoch, rows, i, held.stamp)
                self._track_last.move_to_end(tid)
        if split_rows:
            out.append(Released(held.stamp, np.array(split_rows, dtype=rows.dtype), 'split', fix.epoch,
                                held.stamp - fix.stamp, fix.map_from_odom))
        out.append(Released(held.stamp, rows, 'data', fix.epoch, held.stamp - fix.stamp, fix.map_from_odom))
        self.counts['released'] += 1
        return out

    def _forget_old_tracks(self) -> None:
        if self._last_released is None:
            return
        horizon = self._last_released - self.track_memory
        remembered = self._track_last
        while remembered and next(iter(remembered.values()))[3] < horizon:
            remembered.popitem(last=False)

    @property
    def pending(self) -> int:
        """Held messages."""
        return len(self._held)
