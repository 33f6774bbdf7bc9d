"""Position errors of completed tracks (``map``) against the true positions of the people they
follow (simulator ground truth), m.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from .tracking_metrics import nearest_stamp

__all__ = ['TrackPositionErrors', 'completed_track_errors']


@dataclasses.dataclass
class TrackPositionErrors:
    """Position errors of completed tracks against the person each one follows.

    Attributes:
        errors: every observation's distance to its person's true position, m.
        per_track_median: median error of each evaluated track, m.
        purity: per track, the fraction of observations whose nearest true person (within the
            threshold) is the track's person.
        matched_person: per track, the ground-truth id it follows (-1 if none within the threshold).
        unmatched_points: observations with no ground-truth frame within ``max_offset``.
    """

    errors: np.ndarray
    per_track_median: np.ndarray
    purity: np.ndarray
    matched_person: np.ndarray
    unmatched_points: int

    def summary(self) -> dict:
        """Median, 95th percentile and maximum of the errors (m), and the median purity."""
        e = self.errors
        return {'points': int(len(e)), 'tracks': int(len(self.per_track_median)),
                'median_m': float(np.median(e)) if len(e) else float('nan'),
                'p95_m': float(np.percentile(e, 95)) if len(e) else float('nan'),
                'max_m': float(e.max()) if len(e) else float('nan'),
                'median_purity': float(np.median(self.purity)) if len(self.purity) else float('nan')}


def completed_track_errors(tracks: Sequence, gt: Sequence[tuple[float, np.ndarray, np.ndarray]],
                           threshold: float = 1.0, max_offset: float = 0.005) -> TrackPositionErrors:
    """Distances between completed tracks (``map``) and the true positions of the people they follow.

    Each track is assigned the ground-truth person that is nearest (within ``threshold``) at most
    of its observations; its errors are then the distances to that person at every observation
    where the person's true position is known.

    Args:
        tracks: :class:`pedsem_ros.core.tracks.Track` objects in ``map``.
        gt: ``(stamp s, ids, xy)`` per ground-truth message in ``map``, in time order.
        threshold: nearest-person radius for the assignment, m.
        max_offset: largest stamp difference between an observation and a ground-truth frame, s.
    """
    gt_t = np.array([g[0] for g in gt]) if gt else np.zeros(0)
    all_err, medians, purity, person = [], [], [], []
    unmatched = 0
    for tr in tracks:
        nearest_ids, frames = [], []
        for t, xy in zip(tr.t, tr.xy):
            j = nearest_stamp(gt_t, t, max_offset)
            if j is None:
                unmatched += 1
                continue
            ids, pos = gt[j][1], gt[j][2]
            frames.append((xy, ids, pos))
            if len(ids):
                d = np.hypot(pos[:, 0] - xy[0], pos[:, 1] - xy[1])
                k = int(d.argmin())
                nearest_ids.append(int(ids[k]) if d[k] <= threshold else -1)
            else:
                nearest_ids.append(-1)
        valid = [i for i in nearest_ids if i >= 0]
        if not valid:
            person.append(-1)
            purity.append(0.0)
            continue
        values, counts = np.unique(valid, return_counts=True)
        pid = int(values[counts.argmax()])
        person.append(pid)
        purity.append(float(counts.max()) / len(nearest_ids))
        errs = [float(np.hypot(*(pos[ids == pid][0] - xy))) for xy, ids, pos in frames if (ids == pid).any()]
        all_err.extend(errs)
        medians.append(float(np.median(errs)))
    return TrackPositionErrors(np.array(all_err), np.array(medians), np.array(purity), np.array(person), unmatched)
