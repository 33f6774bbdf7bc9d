"""Completed pedestrian tracks in the ``map`` frame: the unit that flows from aggregation to learning.

A track is the paper's ``s = {t_1..t_n}``, ``t_i = <x_i, y_i, v_i, θ_i>`` (Section III-B), kept with
its timestamps and velocity components so that every later stage can derive what it needs.
The flat structured form (:data:`COMPLETED_TRACK_DTYPE`) is what travels on the
``pedestrians/completed_tracks`` topic and what the track store holds; see docs/interfaces.md.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import numpy as np
import numpy.typing as npt

from .arrays import FloatArray, RecordArray

__all__ = ['Track', 'COMPLETED_TRACK_DTYPE', 'tracks_to_points', 'points_to_tracks']

#: One row per observation of a completed track. Positions in ``map`` (m), velocities (m/s),
#: ``heading`` = atan2(vy, vx) in (-pi, pi] (rad), ``stamp`` in seconds of ROS time.
COMPLETED_TRACK_DTYPE = np.dtype([
    ('track_id', '<u4'),
    ('stamp', '<f8'),
    ('x', '<f4'),
    ('y', '<f4'),
    ('vx', '<f4'),
    ('vy', '<f4'),
    ('speed', '<f4'),
    ('heading', '<f4'),
])


@dataclasses.dataclass
class Track:
    """One pedestrian's completed track in ``map``.

    Attributes:
        track_id: identifier, unique within a collection (the aggregation store's id).
        t: observation times, seconds, shape ``(n,)``, strictly increasing.
        xy: positions in ``map``, metres, shape ``(n, 2)``.
        v: velocities in ``map``, m/s, shape ``(n, 2)``.
    """

    track_id: int
    t: FloatArray
    xy: FloatArray
    v: FloatArray

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=np.float64).reshape(-1)
        self.xy = np.asarray(self.xy, dtype=np.float64).reshape(-1, 2)
        self.v = np.asarray(self.v, dtype=np.float64).reshape(-1, 2)
        if not (len(self.t) == len(self.xy) == len(self.v)):
            raise ValueError(f'track {self.track_id}: t, xy and v lengths differ '
                             f'({len(self.t)}, {len(self.xy)}, {len(self.v)})')

    def __len__(self) -> int:
        return len(self.t)

    @property
    def speed(self) -> FloatArray:
        """Speed at each observation, m/s."""
        speed: FloatArray = np.hypot(self.v[:, 0], self.v[:, 1])
        return speed

    @property
    def heading(self) -> FloatArray:
        """Moving direction at each observation, rad in (-pi, pi]."""
        heading: FloatArray = np.arctan2(self.v[:, 1], self.v[:, 0])
        return heading

    @property
    def duration(self) -> float:
        """Seconds from the first to the last observation."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    @classmethod
    def from_positions(cls, track_id: int, t: npt.ArrayLike, xy: npt.ArrayLike) -> Track:
        """Build a track from timed positions (s, m), with velocities by central differences."""
        times = np.asarray(t, dtype=np.float64)
        positions = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        v: FloatArray
        if len(times) >= 2:
            # One axis asked, one array returned: numpy's stubs type the result as a tuple.
            v = np.gradient(positions, times, axis=0)  # type: ignore[assignment]
        else:
            v = np.zeros_like(positions)
        return cls(track_id, times, positions, v)


def tracks_to_points(tracks: Iterable[Track]) -> RecordArray:
    """Tracks -> one :data:`COMPLETED_TRACK_DTYPE` array, rows grouped by track, in time order."""
    parts: list[RecordArray] = []
    for track in tracks:
        rows = np.empty(len(track), dtype=COMPLETED_TRACK_DTYPE)
        rows['track_id'] = track.track_id
        rows['stamp'] = track.t
        rows['x'] = track.xy[:, 0]
        rows['y'] = track.xy[:, 1]
        rows['vx'] = track.v[:, 0]
        rows['vy'] = track.v[:, 1]
        rows['speed'] = track.speed
        rows['heading'] = track.heading
        parts.append(rows)
    if not parts:
        return np.empty(0, dtype=COMPLETED_TRACK_DTYPE)
    return np.concatenate(parts)


def points_to_tracks(points: npt.ArrayLike) -> list[Track]:
    """Inverse of :func:`tracks_to_points`: group rows by ``track_id`` (sorted by time within a track)."""
    points = np.asarray(points)
    missing = set(COMPLETED_TRACK_DTYPE.names or ()) - set(points.dtype.names or ())
    if missing - {'speed', 'heading'}:
        raise ValueError(f'completed-track points lack fields {sorted(missing)}')
    if points.size == 0:
        return []
    order = np.lexsort((points['stamp'], points['track_id']))
    points = points[order]
    ids = points['track_id']
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    ends = np.r_[starts[1:], len(points)]
    out: list[Track] = []
    for a, b in zip(starts, ends):
        chunk = points[a:b]
        out.append(Track(int(chunk['track_id'][0]), chunk['stamp'],
                         np.column_stack([chunk['x'], chunk['y']]),
                         np.column_stack([chunk['vx'], chunk['vy']])))
    return out


def total_observations(tracks: Sequence[Track]) -> int:
    """Number of observations (tuples) over all tracks."""
    return int(sum(len(t) for t in tracks))
