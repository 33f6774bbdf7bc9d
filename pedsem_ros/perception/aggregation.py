"""Collect each pedestrian's observations in ``map`` into completed tracks (paper Section III-A).

Input: the "tracked pedestrians" rows of docs/interfaces.md in ``map`` (one message per tracker
cycle, every live track, plus ``status = 2`` rows for tracks that ended this cycle). Output:
completed :class:`~pedsem_ros.core.tracks.Track` objects, the paper's ``s = {<x, y, v, θ>}``.

Rules:

* Only *confirmed* rows (``status = 1``) are collected. Tentative rows never are, so a track
  that was never confirmed never produces a completed track.
* By default only rows that carry a new detection are collected: the tracker publishes its
  prediction while a person is briefly unseen (``hits`` unchanged); those coasted rows are
  skipped (``keep_coasted`` keeps them). So a track's tail after the person left is not stored.
* A track completes when the tracker (or the global-frame stage, after a localisation jump)
  reports it ended (``status = 2``; the ended row itself is not an observation), when it has
  not been seen for ``timeout`` seconds of message time, when it reaches ``max_points``
  (it is then cut and continues as a new track), or on :meth:`TrackAggregator.flush`.
* A completed track with fewer than ``min_points`` observations or shorter than
  ``min_duration`` seconds is discarded (counted).
* A row whose stamp is not later than the track's last observation is skipped (counted), so
  every completed track has strictly increasing stamps.

The aggregator keeps no durable state: only completed tracks are made durable (by
:mod:`pedsem_ros.perception.track_store`); tracks in progress at a crash are lost, by design.
"""
from __future__ import annotations

import dataclasses
import math
from collections import Counter

import numpy as np

from pedsem_ros.core.tracks import Track

__all__ = ['CompletedTrack', 'TrackAggregator', 'AggregationError', 'REQUIRED_FIELDS']

#: Fields the aggregator reads from the tracked-pedestrian rows.
REQUIRED_FIELDS = ('track_id', 'x', 'y', 'vx', 'vy', 'hits', 'status')

_STATUS_CONFIRMED = 1
_STATUS_ENDED = 2


class AggregationError(ValueError):
    """Rows the aggregator cannot read (missing fields, non-finite stamp)."""


@dataclasses.dataclass
class CompletedTrack:
    """A completed track, before the store gives it a durable id.

    Attributes:
        source_id: the tracker's id of the track.
        track: the observations in ``map``; ``track.track_id`` equals ``source_id``.
        reason: ``'ended'``, ``'timeout'``, ``'max_points'`` or ``'flush'``.
    """

    source_id: int
    track: Track
    reason: str


class _Open:
    __slots__ = ('t', 'x', 'y', 'vx', 'vy', 'last_hits', 'last_seen')

    def __init__(self) -> None:
        self.t: list[float] = []
        self.x: list[float] = []
        self.y: list[float] = []
        self.vx: list[float] = []
        self.vy: list[float] = []
        self.last_hits = -1
        self.last_seen = -math.inf


class TrackAggregator:
    """Turn per-cycle tracked-pedestrian rows in ``map`` into completed tracks.

    Args:
        timeout: a track unseen for this long (message time) is completed, s.
        min_points: completed tracks with fewer observations are discarded.
        min_duration: completed tracks shorter than this are discarded, s.
        max_points: a track reaching this many observations is completed and continues anew.
        keep_coasted: also collect rows without a new detection (``hits`` unchanged).
        max_open_tracks: open tracks at most; the least recently seen is completed first.
    """

    def __init__(self, *, timeout: float = 2.0, min_points: int = 5, min_duration: float = 0.5,
                 max_points: int = 10000, keep_coasted: bool = False, max_open_tracks: int = 1000) -> None:
        self.timeout = timeout
        self.min_points = min_points
        self.min_duration = min_duration
        self.max_points = max_points
        self.keep_coasted = keep_coasted
        self.max_open_tracks = max_open_tracks
        if not (math.isfinite(timeout) and timeout > 0.0):
            raise ValueError(f'timeout must be positive, got {timeout!r}')
        if not (math.isfinite(min_duration) and min_duration >= 0.0):
            raise ValueError(f'min_duration must be >= 0, got {min_duration!r}')
        if int(min_points) < 1 or int(max_points) < 2 or int(max_open_tracks) < 1:
            raise ValueError('min_points >= 1, max_points >= 2 and max_open_tracks >= 1 are required')
        self._open: dict[int, _Open] = {}
        self.last_stamp_: float | None = None
        #: counts by reason: completed_<reason>, discarded_short, stale_rows, out_of_order, ...
        self.counts: Counter = Counter()

    @property
    def open_track_ids(self) -> list[int]:
        """Tracker ids of the tracks being collected."""
        return sorted(self._open)

    def update(self, stamp: float, rows: np.ndarray) -> list[CompletedTrack]:
        """Take one tracked-pedestrian message.

        Args:
            stamp: the message stamp, s (every row is an observation at this time).
            rows: structured array with at least :data:`REQUIRED_FIELDS`, positions in ``map`` (m),
                velocities m/s.

        Returns:
            The tracks completed by this message (ended, timed out, or cut at ``max_points``).

        Raises:
            AggregationError: fields are missing or the stamp is not finite. A message older
            than the previous one is not an error: it is skipped and counted (``out_of_order``).
        """
        stamp = float(stamp)
        if not math.isfinite(stamp):
            raise AggregationError(f'stamp is not finite: {stamp!r}')
        names = set(rows.dtype.names or ())
        missing = [f for f in REQUIRED_FIELDS if f not in names]
        if missing:
            raise AggregationError(f'tracked rows lack fields {missing}')
        if self.last_stamp_ is not None and stamp < self.last_stamp_:
            self.counts['out_of_order'] += 1
            return []
        self.last_stamp_ = stamp
        done: list[CompletedTrack] = []
        finite = (np.isfinite(rows['x']) & np.isfinite(rows['y'])
                  & np.isfinite(rows['vx']) & np.isfinite(rows['vy']))
        self.counts['non_finite_rows'] += int((~finite).sum())
        for tid, status, hits, x, y, vx, vy in zip(
                rows['track_id'][finite].tolist(), rows['status'][finite].tolist(),
                rows['hits'][finite].tolist(), rows['x'][finite].tolist(), rows['y'][finite].tolist(),
                rows['vx'][finite].tolist(), rows['vy'][finite].tolist()):
            if status == _STATUS_ENDED:
                track = self._open.pop(tid, None)
                if track is not None:
                    self._finish(tid, track, 'ended', done)
                continue
            if status != _STATUS_CONFIRMED:
                continue
            track = self._open.get(tid)
            if track is None:
                if len(self._open) >= int(self.max_open_tracks):
                    oldest = min(self._open, key=lambda k: self._open[k].last_seen)
                    self._finish(oldest, self._open.pop(oldest), 'capacity', done)
                track = self._open[tid] = _Open()
            track.last_seen = stamp
            if not self.keep_coasted and hits == track.last_hits:
                self.counts['coasted_rows'] += 1
                continue
            track.last_hits = hits
            if track.t and stamp <= track.t[-1]:
                self.counts['stale_rows'] += 1
                continue
            track.t.append(stamp)
            track.x.append(x)
            track.y.append(y)
            track.vx.append(vx)
            track.vy.append(vy)
            if len(track.t) >= int(self.max_points):
                self._finish(tid, self._open.pop(tid), 'max_points', done)
                # the same person goes on as a new track that must see a new detection first
                fresh = self._open[tid] = _Open()
                fresh.last_hits, fresh.last_seen = hits, stamp
        done.extend(self.expire(stamp))
        return done

    def expire(self, now: float) -> list[CompletedTrack]:
        """Complete every open track last seen more than ``timeout`` before ``now`` (s)."""
        done: list[CompletedTrack] = []
        for tid in [k for k, v in self._open.items() if now - v.last_seen > self.timeout]:
            self._finish(tid, self._open.pop(tid), 'timeout', done)
        return done

    def flush(self) -> list[CompletedTrack]:
        """Complete every open track (end of data, graceful shutdown)."""
        done: list[CompletedTrack] = []
        for tid in sorted(self._open):
            self._finish(tid, self._open.pop(tid), 'flush', done)
        return done

    def split(self, track_ids) -> list[CompletedTrack]:
        """Complete these open tracks now; later rows with the same ids start new tracks."""
        done: list[CompletedTrack] = []
        for tid in track_ids:
            track = self._open.pop(int(tid), None)
            if track is not None:
                self._finish(int(tid), track, 'split', done)
        return done

    def _finish(self, tid: int, track: _Open, reason: str, done: list[CompletedTrack]) -> None:
        n = len(track.t)
        if n == 0:
            return
        if n < int(self.min_points) or track.t[-1] - track.t[0] < self.min_duration:
            self.counts['discarded_short'] += 1
            return
        self.counts[f'completed_{reason}'] += 1
        done.append(CompletedTrack(tid, Track(tid, np.array(track.t), np.column_stack([track.x, track.y]),
                                              np.column_stack([track.vx, track.vy])), reason))
