"""Track classification into moving / static / noisy (paper III-B).

The paper classifies completed tracks "based on several features about the track, such as track
length, moving speed, etc." and keeps only the moving ones for activity learning; it gives no
thresholds. Here every feature is one a reviewer can recompute by hand from a track, and every
threshold is a constructor argument (and a node parameter). Features, per track (``map`` frame):

==========================  ====================================================================
``n_points``                observations
``duration``                last minus first stamp, s
``path_length``             sum of the step lengths between consecutive positions, m
``net_displacement``        distance from the first to the last position, m
``straightness``            ``net_displacement / path_length`` in [0, 1] (0 for a zero path)
``median_speed``            median of the tracked speed ``|v|``, m/s
``speed_iqr``               interquartile range of ``|v|``, m/s
``heading_change_rate``     sum of the absolute wrapped changes of the velocity heading between
                            consecutive observations moving at >= ``heading_min_speed``,
                            divided by the duration, rad/s
``implausible_fraction``    fraction of steps whose position-difference speed exceeds
                            ``max_plausible_speed`` (a jump no pedestrian makes)
==========================  ====================================================================

Rules, applied in this order (first match wins):

1. **noisy** if too short: fewer than ``min_points`` observations or shorter than ``min_duration``;
2. **noisy** if implausible: ``implausible_fraction > max_implausible_fraction``;
3. **static** if ``net_displacement <= static_max_displacement`` and
   ``median_speed <= static_max_median_speed`` and ``duration >= static_min_duration``;
4. **moving** if ``net_displacement >= moving_min_displacement``,
   ``median_speed >= moving_min_median_speed``, ``straightness >= moving_min_straightness``,
   ``heading_change_rate <= max_heading_change_rate`` and ``speed_iqr <= max_speed_iqr``;
5. **noisy** otherwise (erratic, or neither clearly standing nor clearly walking).
"""
from __future__ import annotations

import enum
from collections.abc import Sequence

import numpy as np

from ..core.tracks import Track
from .circular import abs_angle_difference

__all__ = ['TrackClass', 'TRACK_FEATURE_DTYPE', 'TrackClassifier', 'track_features']


class TrackClass(enum.IntEnum):
    """Classes of a completed track."""

    MOVING = 0
    STATIC = 1
    NOISY = 2


#: One row of features per track (units in the module docstring).
TRACK_FEATURE_DTYPE = np.dtype([
    ('track_id', '<i8'),
    ('n_points', '<i8'),
    ('duration', '<f8'),
    ('path_length', '<f8'),
    ('net_displacement', '<f8'),
    ('straightness', '<f8'),
    ('median_speed', '<f8'),
    ('speed_iqr', '<f8'),
    ('heading_change_rate', '<f8'),
    ('implausible_fraction', '<f8'),
])


def _grouped_quantiles(values: np.ndarray, group: np.ndarray, starts: np.ndarray, counts: np.ndarray,
                       qs: Sequence[float]) -> list[np.ndarray]:
    """Per-group linear-interpolated quantiles of ``values`` (groups contiguous, non-empty)."""
    order = np.lexsort((values, group))
    sorted_values = values[order]
    out = []
    for q in qs:
        pos = starts + q * (counts - 1)
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, starts + counts - 1)
        frac = pos - lo
        out.append(sorted_values[lo] * (1.0 - frac) + sorted_values[hi] * frac)
    return out


def track_features(tracks: Sequence[Track], max_plausible_speed: float = 3.0,
                   heading_min_speed: float = 0.3) -> np.ndarray:
    """Compute :data:`TRACK_FEATURE_DTYPE` rows for ``tracks`` (vectorised over all observations).

    Args:
        tracks: completed tracks in ``map``.
        max_plausible_speed: step speed (m/s) above which a step counts as implausible.
        heading_min_speed: speed (m/s) below which the velocity heading is ignored (undefined).
    """
    n_tracks = len(tracks)
    feats = np.zeros(n_tracks, dtype=TRACK_FEATURE_DTYPE)
    if n_tracks == 0:
        return feats
    counts = np.array([len(t) for t in tracks], dtype=np.int64)
    feats['track_id'] = [t.track_id for t in tracks]
    feats['n_points'] = counts
    nonempty = counts > 0
    if not np.any(nonempty):
        return feats
    kept = [t for t in tracks if len(t) > 0]
    kept_counts = counts[nonempty]
    starts = np.r_[0, np.cumsum(kept_counts)[:-1]]
    ends = starts + kept_counts - 1
    group = np.repeat(np.arange(len(kept)), kept_counts)
    t = np.concatenate([tr.t for tr in kept])
    xy = np.concatenate([tr.xy for tr in kept])
    v = np.concatenate([tr.v for tr in kept])
    speed = np.hypot(v[:, 0], v[:, 1])

    duration = t[ends] - t[starts]
    net = np.hypot(*(xy[ends] - xy[starts]).T)
    # Steps between consecutive observations of the same track.
    same = group[1:] == group[:-1]
    step_len = np.hypot(*(xy[1:] - xy[:-1]).T)
    step_dt = t[1:] - t[:-1]
    step_group = group[1:][same]
    step_len = step_len[same]
    step_dt = step_dt[same]
    n_steps = np.bincount(step_group, minlength=len(kept))
    path = np.bincount(step_group, weights=step_len, minlength=len(kept))
    with np.errstate(divide='ignore', invalid='ignore'):
        step_speed = np.where(step_dt > 0.0, step_len / step_dt, np.inf)
        implausible = np.bincount(step_group, weights=(step_speed > max_plausible_speed).astype(np.float64),
                                  minlength=len(kept))
        implausible_fraction = np.where(n_steps > 0, implausible / np.maximum(n_steps, 1), 0.0)
        straightness = np.where(path > 0.0, np.minimum(net / np.where(path > 0.0, path, 1.0), 1.0), 0.0)
    heading = np.arctan2(v[:, 1], v[:, 0])
    valid = speed >= heading_min_speed
    turn_ok = same & valid[1:] & valid[:-1]
    turn = abs_angle_difference(heading[1:], heading[:-1])
    total_turn = np.bincount(group[1:][turn_ok], weights=turn[turn_ok], minlength=len(kept))
    with np.errstate(divide='ignore', invalid='ignore'):
        turn_rate = np.where(duration > 0.0, total_turn / np.where(duration > 0.0, duration, 1.0), 0.0)
    median, q1, q3 = _grouped_quantiles(speed, group, starts, kept_counts, (0.5, 0.25, 0.75))

    rows = feats[nonempty]
    rows['duration'] = duration
    rows['path_length'] = path
    rows['net_displacement'] = net
    rows['straightness'] = straightness
    rows['median_speed'] = median
    rows['speed_iqr'] = q3 - q1
    rows['heading_change_rate'] = turn_rate
    rows['implausible_fraction'] = implausible_fraction
    feats[nonempty] = rows
    return feats


class TrackClassifier:
    """Rule-based moving / static / noisy classifier (rules and units in the module docstring).

    Distances in m, speeds in m/s, durations in s, rates in rad/s.
    """

    def __init__(self, min_points: int = 5, min_duration: float = 3.0,
                 max_plausible_speed: float = 3.0, max_implausible_fraction: float = 0.1,
                 static_max_displacement: float = 1.0, static_max_median_speed: float = 0.3,
                 static_min_duration: float = 5.0,
                 moving_min_displacement: float = 2.0, moving_min_median_speed: float = 0.3,
                 moving_min_straightness: float = 0.5, max_heading_change_rate: float = 1.5,
                 max_speed_iqr: float = 1.0, heading_min_speed: float = 0.3) -> None:
        self.min_points = min_points
        self.min_duration = min_duration
        self.max_plausible_speed = max_plausible_speed
        self.max_implausible_fraction = max_implausible_fraction
        self.static_max_displacement = static_max_displacement
        self.static_max_median_speed = static_max_median_speed
        self.static_min_duration = static_min_duration
        self.moving_min_displacement = moving_min_displacement
        self.moving_min_median_speed = moving_min_median_speed
        self.moving_min_straightness = moving_min_straightness
        self.max_heading_change_rate = max_heading_change_rate
        self.max_speed_iqr = max_speed_iqr
        self.heading_min_speed = heading_min_speed

    def features(self, tracks: Sequence[Track]) -> np.ndarray:
        """:data:`TRACK_FEATURE_DTYPE` rows of ``tracks``."""
        return track_features(tracks, self.max_plausible_speed, self.heading_min_speed)

    def classify_features(self, feats: np.ndarray) -> np.ndarray:
        """Apply the rules to feature rows -> int array of :class:`TrackClass` values."""
        labels = np.full(len(feats), int(TrackClass.NOISY), dtype=np.int64)
        short = (feats['n_points'] < self.min_points) | (feats['duration'] < self.min_duration)
        implausible = feats['implausible_fraction'] > self.max_implausible_fraction
        static = ((feats['net_displacement'] <= self.static_max_displacement)
                  & (feats['median_speed'] <= self.static_max_median_speed)
                  & (feats['duration'] >= self.static_min_duration))
        moving = ((feats['net_displacement'] >= self.moving_min_displacement)
                  & (feats['median_speed'] >= self.moving_min_median_speed)
                  & (feats['straightness'] >= self.moving_min_straightness)
                  & (feats['heading_change_rate'] <= self.max_heading_change_rate)
                  & (feats['speed_iqr'] <= self.max_speed_iqr))
        eligible = ~short & ~implausible
        labels[eligible & static] = int(TrackClass.STATIC)
        labels[eligible & ~static & moving] = int(TrackClass.MOVING)
        return labels

    def predict(self, tracks: Sequence[Track]) -> np.ndarray:
        """Class of each track (int array of :class:`TrackClass` values)."""
        return self.classify_features(self.features(tracks))
