"""Laser person detection on real outdoor scans: precision/recall, AP, best-F1 threshold and recall per range band, learned vs naive.

    python bench/bench_detection_real.py --data DIR [--models models] [--radius 0.5] [--threshold 0.5]
                                         [--block-seconds 60] [--band 2]

DIR is ``person_following_outdoor_1/`` of leg_tracker_benchmarks (Leigh et al., ICRA 2015; BSD-3):
7,170 scans of a Hokuyo URG-04LX-like laser (245 beams, 5.6 m) on a robot following one person
outdoors, with 6,179 hand-labelled person positions. The tree model is not trained on it. Its
score calibration is (:mod:`pedsem_ros.perception.calibrate_detector`): the scans are split in
time blocks of ``--block-seconds`` (the model's own split is read from its file); the even blocks
fit the calibration, the odd blocks are **held out**, and the figures that matter are those.

Protocols. *held-out blocks* and *calibration blocks*: the labelled scans of each part. *labelled
frames*: all 6,179 scans that carry a label (the usual way for sparsely annotated data; in the 991
other scans the followed person is often visible but unlabelled, e.g. the 859-scan run from scan
1843 to 2701, so detections there are not errors). *all frames*: every scan is scored and any
detection in an unlabelled scan is a false positive.

Matching: precision/recall/F1 at ``--threshold`` and per range band use Hungarian matching per
scan within ``--radius``; AP and the best-F1 point use the precision-recall curve of
score-ordered greedy matching (:mod:`pedsem_ros.evaluation.detection_metrics`). Range bands are
``--band`` m wide from the sensor up to its range_max; a person counts in the band of its own
range. *one-cluster people* are the labelled people with exactly one leg-sized cluster (no wider
than the detector's max_cluster_width) within the match radius: their recall at the threshold is
printed apart.

The naive detector is the reference of the project brief: jump-distance segmentation (0.13 m),
clusters of leg width (0.05-0.25 m) or body width (0.25-0.6 m), legs closer than 0.6 m paired;
its score ranks pairs (1.0) above body-width clusters (0.7) above single legs (0.4).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pedsem_ros.evaluation.detection_metrics import (  # noqa: E402
    load_person_following_benchmark,
    pr_curve,
    precision_recall,
    range_bands,
)
from pedsem_ros.perception.calibrate_detector import time_block_split  # noqa: E402
from pedsem_ros.perception.detector import (  # noqa: E402
    LaserDetectorParams,
    LaserPersonDetector,
    non_maximum_suppression,
)
from pedsem_ros.perception.leg_classifier import TreeEnsembleClassifier  # noqa: E402
from pedsem_ros.perception.score_calibration import KIND_NAMES  # noqa: E402
from pedsem_ros.perception.segmentation import SegmentationParams, segment_scan  # noqa: E402


def naive_detect(ranges, angle_min, angle_increment, range_min, range_max):
    """(xy (H, 2), score (H,)) of the naive width-and-pairing detector."""
    seg = segment_scan(ranges, angle_min, angle_increment, range_min, range_max,
                       SegmentationParams(jump_distance=0.13, min_points=3))
    if seg.n_clusters == 0:
        return np.zeros((0, 2)), np.zeros(0)
    ends = seg.starts + seg.counts - 1
    width = np.linalg.norm(seg.xy[ends] - seg.xy[seg.starts], axis=1)
    c = seg.centroids()
    leg = (width >= 0.05) & (width <= 0.25)
    body = (width > 0.25) & (width <= 0.6)
    legs = c[leg]
    xy = [legs, c[body]]
    score = [np.full(len(legs), 0.4), np.full(int(body.sum()), 0.7)]
    if len(legs) > 1:
        d = np.linalg.norm(legs[:, None] - legs[None], axis=2)
        i, j = np.nonzero(np.triu(d <= 0.6, 1))
        xy.append(0.5 * (legs[i] + legs[j]))
        score.append(np.ones(i.size))
    xy, score = np.concatenate(xy), np.concatenate(score)
    keep = non_maximum_suppression(xy, score, 0.45)
    return xy[keep], score[keep]


def run(seq, detect):
    frames, xys, scores = [], [], []
    t0 = time.perf_counter()
    for k in range(len(seq.ranges)):
        xy, score = detect(seq.ranges[k], seq.angle_min, seq.angle_increment, seq.range_min, seq.range_max)
        frames.append(np.full(len(score), k))
        xys.append(xy)
        scores.append(score)
    ms = 1e3 * (time.perf_counter() - t0) / len(seq.ranges)
    return np.concatenate(frames), np.concatenate(xys).reshape(-1, 2), np.concatenate(scores), ms


def one_cluster_people(seq, detector, radius):
    """(M,) True for the labelled people with exactly one leg-sized cluster within radius m."""
    out = np.zeros(len(seq.gt_xy), dtype=bool)
    for g in range(len(seq.gt_xy)):  # one scan per label
        k = seq.gt_frame[g]
        seg = detector.segment(seq.ranges[k], seq.angle_min, seq.angle_increment, seq.range_min, seq.range_max)
        c = seg.centroids()
        out[g] = int((np.hypot(c[:, 0] - seq.gt_xy[g, 0], c[:, 1] - seq.gt_xy[g, 1]) <= radius).sum()) == 1
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--data', type=Path, required=True, help='person_following_outdoor_1 directory')
    ap.add_argument('--models', type=Path, default=ROOT / 'models')
    ap.add_argument('--radius', type=float, default=0.5)
    ap.add_argument('--threshold', type=float, default=0.5, help='score threshold of the learned detector')
    ap.add_argument('--block-seconds', type=float, default=None,
                    help="time-block length of the split, s (default: the model's calibration split, else 60)")
    ap.add_argument('--band', type=float, default=2.0, help='width of the range bands, m')
    args = ap.parse_args()
    seq = load_person_following_benchmark(str(args.data))
    n = len(seq.ranges)
    model = TreeEnsembleClassifier.load(args.models / 'leg_detector.json')
    cal = model.calibration
    block = args.block_seconds or float((cal.info or {}).get('block_seconds', 60.0) if cal else 60.0)
    labelled = np.zeros(n, dtype=bool)
    labelled[seq.gt_frame] = True
    fit_part = time_block_split(seq.stamp, block)
    protocols = {'held-out blocks': labelled & ~fit_part, 'calibration blocks': labelled & fit_part,
                 'labelled frames': labelled, 'all frames': np.ones(n, dtype=bool)}
    rng = np.hypot(*seq.gt_xy.T)
    print(f'{n} scans, {len(seq.gt_xy)} labelled positions in {labelled.sum()} scans; '
          f'label range {rng.min():.2f}-{rng.max():.2f} m; sensor range_max {seq.range_max:.2f} m')
    n_blocks = int(np.ceil((seq.stamp.max() - seq.stamp.min()) / block + 1e-9))
    print(f'split: {n_blocks} time blocks of {block:g} s; calibration = even blocks ({fit_part.sum()} scans, '
          f'{(labelled & fit_part).sum()} labelled), held out = odd blocks ({(~fit_part).sum()} scans, '
          f'{(labelled & ~fit_part).sum()} labelled)')
    if cal is None:
        print('the model has no score calibration: uncalibrated scores (pair sqrt(p1 p2), single 0.6 p)')
    else:
        kinds = ', '.join(f'{k} {a:.2f}/{b:+.2f}' for k, a, b in zip(KIND_NAMES, cal.slope, cal.intercept))
        print(f'score calibration (slope/intercept per kind): {kinds}; best-F1 shift {cal.f1_log_odds:+.3f} '
              f"(fitted on {(cal.info or {}).get('labelled_scans', '?')} labelled scans)")

    learned = LaserPersonDetector(model, LaserDetectorParams())

    def learned_detect(*scan):
        h = learned.detect(*scan)
        return h.xy, h.score

    single = one_cluster_people(seq, learned, args.radius)
    print(f'one-cluster people: {single.sum()} of {len(single)} ({100 * single.mean():.0f} %)')
    detectors = {'learned (pedsem_ros)': (learned_detect, args.threshold), 'naive baseline': (naive_detect, 0.7)}
    print(f'\nmatch radius {args.radius} m; P/R/F1 at the given threshold (Hungarian), AP (greedy by score), '
          f'the best-F1 point of the curve, and the recall of one-cluster people at the threshold')
    print(f"{'detector':22s} {'protocol':18s} {'thr':>5s} {'P':>6s} {'R':>6s} {'F1':>6s} {'AP':>6s} | best F1: "
          f"{'F1':>6s} {'thr':>6s} | 1-cluster R   ms/scan")
    edges = np.arange(0.0, seq.range_max + args.band, args.band)
    bands = {}
    for name, (detect, thr) in detectors.items():
        f, xy, s, ms = run(seq, detect)
        for proto, mask in protocols.items():
            k = mask[f]
            g = mask[seq.gt_frame]
            a = (f[k], xy[k], s[k], seq.gt_frame[g], seq.gt_xy[g])
            pr = precision_recall(*a, radius=args.radius, threshold=thr)
            curve = pr_curve(*a, radius=args.radius)
            best = curve.best_f1()
            g1 = g & single
            r1 = precision_recall(f[k], xy[k], s[k], seq.gt_frame[g1], seq.gt_xy[g1], radius=args.radius,
                                  threshold=thr).recall
            print(f'{name:22s} {proto:18s} {thr:5.2f} {pr.precision:6.3f} {pr.recall:6.3f} {pr.f1:6.3f} '
                  f'{curve.ap:6.3f} |          {best.f1:6.3f} {best.threshold:6.3f} | {r1:6.3f}      {ms:.2f}')
            if proto == 'held-out blocks':
                bands[name] = range_bands(*a, edges=edges, radius=args.radius, threshold=thr)
    print('\nheld-out blocks by range (Hungarian at the threshold): recall (labelled people) and '
          'precision (detections)')
    print(f"{'detector':22s} " + ' '.join(f'{f"{b.low:g}-{b.high:g} m":>29s}' for b in next(iter(bands.values()))))
    for name, rows in bands.items():
        cells = []
        for b in rows:
            r = f'{b.recall:.3f}' if b.n_gt else '  -  '
            p = f'{b.precision:.3f}' if b.n_det else '  -  '
            cells.append(f'R {r} ({b.n_gt:4d}) P {p} ({b.n_det:4d})')
        print(f'{name:22s} ' + ' '.join(f'{c:>29s}' for c in cells))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
