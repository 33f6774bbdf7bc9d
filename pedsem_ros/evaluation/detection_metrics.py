"""Detection metrics against ground truth: precision, recall and average precision at a radius.

Detections and ground truth are given as flat arrays with a frame index per row (one frame = one
scan). A detection matches a ground-truth position of the *same frame* when their distance is
at most ``radius`` (m, in whatever common frame both are expressed); each side matches at most
once.

Two matchings are used, and every function says which:

* **Hungarian** (``scipy.optimize.linear_sum_assignment``), for precision/recall at a fixed score
  threshold: per frame, the assignment that maximises the number of matches within the radius,
  and among those minimises the total distance.
* **Greedy by score** (PASCAL VOC style), for the precision-recall curve and average precision:
  per frame, detections are visited in decreasing score and each takes the nearest still
  unmatched ground truth within the radius. Because frames are independent this equals global
  score-ordered greedy matching, and it makes the curve well defined at every threshold.

Average precision is the area under the precision-recall curve with VOC "all points"
interpolation (precision replaced by its running maximum from the right).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment


@dataclass(frozen=True)
class PrecisionRecall:
    """Counts and rates at one threshold: tp, fp, fn (int), precision, recall, f1 in [0, 1]."""

    tp: int
    fp: int
    fn: int
    precision: float
    recall: float
    f1: float
    threshold: float


@dataclass(frozen=True)
class PRCurve:
    """Precision-recall curve of score-ordered greedy matching.

    scores: (N,) detection scores in decreasing order; precision, recall: (N,) after taking the
    detections with score >= scores[i]; ap: VOC all-points average precision; n_gt: ground truth count.
    """

    scores: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    ap: float
    n_gt: int

    def best_f1(self) -> PrecisionRecall:
        """The point of the curve with the highest F1 (ties: the first, i.e. highest threshold)."""
        if self.scores.size == 0:
            return PrecisionRecall(0, 0, self.n_gt, 0.0, 0.0, 0.0, float('inf'))
        f1 = _f1(self.precision, self.recall)
        # Only the last detection of a run of equal scores is a reachable threshold.
        last_of_run = np.concatenate((self.scores[1:] != self.scores[:-1], [True]))
        f1 = np.where(last_of_run, f1, -1.0)
        i = int(np.argmax(f1))
        tp = int(round(self.recall[i] * self.n_gt))
        fp = int(i + 1 - tp)
        return PrecisionRecall(tp, fp, self.n_gt - tp, float(self.precision[i]), float(self.recall[i]),
                               float(f1[i]), float(self.scores[i]))


def _f1(p: np.ndarray, r: np.ndarray) -> np.ndarray:
    s = p + r
    return np.divide(2.0 * p * r, s, out=np.zeros_like(s, dtype=np.float64), where=s > 0)


def _check(det_frame: np.ndarray, det_xy: np.ndarray, gt_frame: np.ndarray, gt_xy: np.ndarray,
           det_score: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    det_frame = np.asarray(det_frame, dtype=np.int64)
    gt_frame = np.asarray(gt_frame, dtype=np.int64)
    det_xy = np.asarray(det_xy, dtype=np.float64).reshape(-1, 2)
    gt_xy = np.asarray(gt_xy, dtype=np.float64).reshape(-1, 2)
    if det_frame.shape != (det_xy.shape[0],) or gt_frame.shape != (gt_xy.shape[0],):
        raise ValueError('frame arrays must have one entry per position')
    if not (np.all(np.isfinite(det_xy)) and np.all(np.isfinite(gt_xy))):
        raise ValueError('positions must be finite')
    if det_score is not None:
        det_score = np.asarray(det_score, dtype=np.float64)
        if det_score.shape != det_frame.shape or not np.all(np.isfinite(det_score)):
            raise ValueError('scores must be finite, one per detection')
    return det_frame, det_xy, gt_frame, gt_xy, det_score


def _frame_slices(frame: np.ndarray) -> dict[int, np.ndarray]:
    order = np.argsort(frame, kind='stable')
    uniq, first = np.unique(frame[order], return_index=True)
    bounds = np.concatenate((first, [order.size]))
    return {int(f): order[bounds[i]:bounds[i + 1]] for i, f in enumerate(uniq)}


def match_hungarian(det_xy: np.ndarray, gt_xy: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Hungarian matching of one frame: (det indices, gt indices) of the matched pairs.

    Maximises the number of pairs within ``radius`` (m), then minimises their summed distance.
    """
    det_xy = np.asarray(det_xy, dtype=np.float64).reshape(-1, 2)
    gt_xy = np.asarray(gt_xy, dtype=np.float64).reshape(-1, 2)
    if det_xy.shape[0] == 0 or gt_xy.shape[0] == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    dist = np.hypot(det_xy[:, None, 0] - gt_xy[None, :, 0], det_xy[:, None, 1] - gt_xy[None, :, 1])
    within = dist <= radius
    # Every pair within the radius is worth more than any sum of distances: cost = d - big.
    big = 2.0 * radius * (min(dist.shape) + 1) + 1.0
    cost = np.where(within, dist - big, 0.0)
    rows, cols = linear_sum_assignment(cost)
    ok = within[rows, cols]
    return rows[ok].astype(np.int64), cols[ok].astype(np.int64)


def match_greedy(det_xy: np.ndarray, det_score: np.ndarray, gt_xy: np.ndarray,
                 radius: float) -> np.ndarray:
    """Score-ordered greedy matching of one frame: (N,) matched gt index per detection, -1 if none."""
    det_xy = np.asarray(det_xy, dtype=np.float64).reshape(-1, 2)
    gt_xy = np.asarray(gt_xy, dtype=np.float64).reshape(-1, 2)
    match = np.full(det_xy.shape[0], -1, dtype=np.int64)
    if det_xy.shape[0] == 0 or gt_xy.shape[0] == 0:
        return match
    dist = np.hypot(det_xy[:, None, 0] - gt_xy[None, :, 0], det_xy[:, None, 1] - gt_xy[None, :, 1])
    dist = np.where(dist <= radius, dist, np.inf)
    taken = np.zeros(gt_xy.shape[0], dtype=bool)
    for i in np.argsort(-np.asarray(det_score, dtype=np.float64), kind='stable'):  # few per frame
        d = np.where(taken, np.inf, dist[i])
        j = int(np.argmin(d))
        if np.isfinite(d[j]):
            match[i] = j
            taken[j] = True
    return match


def _matched_hungarian(det_frame: np.ndarray, det_xy: np.ndarray, gt_frame: np.ndarray, gt_xy: np.ndarray,
                       radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(det matched (N,) bool, gt matched (M,) bool) of Hungarian matching per frame."""
    det_hit = np.zeros(det_xy.shape[0], dtype=bool)
    gt_hit = np.zeros(gt_xy.shape[0], dtype=bool)
    gt_by_frame = _frame_slices(gt_frame)
    for f, di in _frame_slices(det_frame).items():  # loop over frames, not points
        gi = gt_by_frame.get(f)
        if gi is None:
            continue
        rows, cols = match_hungarian(det_xy[di], gt_xy[gi], radius)
        det_hit[di[rows]] = True
        gt_hit[gi[cols]] = True
    return det_hit, gt_hit


def precision_recall(det_frame: np.ndarray, det_xy: np.ndarray, det_score: np.ndarray,
                     gt_frame: np.ndarray, gt_xy: np.ndarray, radius: float = 0.5,
                     threshold: float = 0.5) -> PrecisionRecall:
    """Precision and recall of the detections with score >= threshold (Hungarian per frame)."""
    det_frame, det_xy, gt_frame, gt_xy, det_score = _check(det_frame, det_xy, gt_frame, gt_xy, det_score)
    keep = det_score >= threshold
    det_frame, det_xy = det_frame[keep], det_xy[keep]
    det_hit, _ = _matched_hungarian(det_frame, det_xy, gt_frame, gt_xy, radius)
    tp = int(det_hit.sum())
    fp = int(det_xy.shape[0] - tp)
    fn = int(gt_xy.shape[0] - tp)
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    f1 = float(_f1(np.array([precision]), np.array([recall]))[0])
    return PrecisionRecall(int(tp), fp, fn, float(precision), float(recall), f1, float(threshold))


@dataclass(frozen=True)
class RangeBand:
    """Figures of one range band [low, high) m at one threshold (Hungarian matching per frame).

    n_gt, gt_found: labelled people in the band and those matched (by the person's range);
    n_det, det_true: detections in the band and those matched (by the detection's range);
    recall = gt_found / n_gt, precision = det_true / n_det (NaN when the band is empty).
    """

    low: float
    high: float
    n_gt: int
    gt_found: int
    n_det: int
    det_true: int

    @property
    def recall(self) -> float:
        return self.gt_found / self.n_gt if self.n_gt else float('nan')

    @property
    def precision(self) -> float:
        return self.det_true / self.n_det if self.n_det else float('nan')


def range_bands(det_frame: np.ndarray, det_xy: np.ndarray, det_score: np.ndarray,
                gt_frame: np.ndarray, gt_xy: np.ndarray, edges: np.ndarray, radius: float = 0.5,
                threshold: float = 0.5) -> list[RangeBand]:
    """Recall and precision per range band (edges (B+1,) m, increasing) of the detections with
    score >= threshold. Ranges are distances from the origin of the positions' frame (the sensor).

    One matching over all detections, then binning: a person matched by a detection in the next
    band counts as found in its own band, and that detection as true in its band.
    """
    det_frame, det_xy, gt_frame, gt_xy, det_score = _check(det_frame, det_xy, gt_frame, gt_xy, det_score)
    edges = np.asarray(edges, dtype=np.float64)
    if edges.ndim != 1 or edges.size < 2 or not np.all(np.diff(edges) > 0):
        raise ValueError('edges must be at least two increasing ranges, m')
    keep = det_score >= threshold
    det_frame, det_xy = det_frame[keep], det_xy[keep]
    det_hit, gt_hit = _matched_hungarian(det_frame, det_xy, gt_frame, gt_xy, radius)
    det_band = np.searchsorted(edges, np.hypot(det_xy[:, 0], det_xy[:, 1]), side='right') - 1
    gt_band = np.searchsorted(edges, np.hypot(gt_xy[:, 0], gt_xy[:, 1]), side='right') - 1
    out = []
    for b in range(edges.size - 1):  # a few bands
        d, g = det_band == b, gt_band == b
        out.append(RangeBand(float(edges[b]), float(edges[b + 1]), int(g.sum()), int(gt_hit[g].sum()),
                             int(d.sum()), int(det_hit[d].sum())))
    return out


def pr_curve(det_frame: np.ndarray, det_xy: np.ndarray, det_score: np.ndarray,
             gt_frame: np.ndarray, gt_xy: np.ndarray, radius: float = 0.5) -> PRCurve:
    """Precision-recall curve and VOC all-points AP (greedy score-ordered matching per frame)."""
    det_frame, det_xy, gt_frame, gt_xy, det_score = _check(det_frame, det_xy, gt_frame, gt_xy, det_score)
    n_gt = int(gt_xy.shape[0])
    is_tp = np.zeros(det_xy.shape[0], dtype=bool)
    gt_by_frame = _frame_slices(gt_frame)
    for f, di in _frame_slices(det_frame).items():
        gi = gt_by_frame.get(f)
        if gi is None:
            continue
        is_tp[di] = match_greedy(det_xy[di], det_score[di], gt_xy[gi], radius) >= 0
    order = np.argsort(-det_score, kind='stable')
    scores = det_score[order]
    tp_cum = np.cumsum(is_tp[order])
    n_det = np.arange(1, order.size + 1)
    precision = tp_cum / n_det
    recall = tp_cum / n_gt if n_gt else np.zeros(order.size)
    return PRCurve(scores=scores, precision=precision, recall=recall,
                   ap=average_precision_from_curve(precision, recall), n_gt=n_gt)


def average_precision_from_curve(precision: np.ndarray, recall: np.ndarray) -> float:
    """VOC all-points AP of a curve ordered by decreasing score (recall non-decreasing)."""
    if precision.size == 0:
        return 0.0
    p = np.concatenate(([0.0], precision, [0.0]))
    r = np.concatenate(([0.0], recall, [recall[-1]]))
    envelope = np.maximum.accumulate(p[::-1])[::-1]
    return float(np.sum((r[1:] - r[:-1]) * envelope[1:]))


@dataclass
class ScanSequence:
    """A labelled sequence of 2D scans (laser frame) for detection benchmarks.

    ranges: (N, B) m; angle_min, angle_increment: rad; range_min, range_max: m; stamp: (N,) s;
    gt_frame: (M,) scan index of each labelled position; gt_xy: (M, 2) labelled person positions, m.
    """

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    stamp: np.ndarray
    gt_frame: np.ndarray
    gt_xy: np.ndarray

    @property
    def labelled_frames(self) -> np.ndarray:
        """Sorted indices of the scans with at least one labelled person."""
        return np.unique(self.gt_frame)


def load_person_following_benchmark(directory: str, name: str = 'person_following_outdoor_1') -> ScanSequence:
    """Read ``<name>_scans.npz`` and ``<name>_gt_people.csv`` (leg_tracker_benchmarks, Leigh et al. 2015).

    Labels are aligned on bag time: a label's time is the midpoint between the annotated scan
    and the next one, so it belongs to the last scan with ``bag_time`` before it.
    """
    from pathlib import Path

    base = Path(directory)
    scans = np.load(base / f'{name}_scans.npz')
    gt = np.loadtxt(base / f'{name}_gt_people.csv', delimiter=',', skiprows=1, ndmin=2)
    bag_time = np.asarray(scans['bag_time'], dtype=np.float64)
    frame = np.searchsorted(bag_time, gt[:, 0], side='right') - 1
    ok = frame >= 0
    return ScanSequence(ranges=np.asarray(scans['ranges'], dtype=np.float32),
                        angle_min=float(scans['angle_min']), angle_increment=float(scans['angle_increment']),
                        range_min=float(scans['range_min']), range_max=float(scans['range_max']),
                        stamp=bag_time, gt_frame=frame[ok].astype(np.int64), gt_xy=gt[ok, 2:4].astype(np.float64))
