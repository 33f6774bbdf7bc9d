"""Laser person detection on real outdoor scans: precision/recall at 0.5 m and AP, learned vs naive detector.

    python bench/bench_detection_real.py --data DIR [--models models] [--radius 0.5] [--threshold 0.5]

DIR is ``person_following_outdoor_1/`` of leg_tracker_benchmarks (Leigh et al., ICRA 2015; BSD-3):
7,170 scans of a Hokuyo URG-04LX-like laser (245 beams, 5.6 m) on a robot following one person
outdoors, with 6,179 hand-labelled person positions. None of it is used for training.

Protocols. *labelled frames*: only the 6,179 scans that carry a label are scored (the usual way
for sparsely annotated data; in the 991 other scans the followed person is often visible but
unlabelled, e.g. the 859-scan run from scan 1843 to 2701, so detections there are not errors).
*all frames*: every scan is scored and any detection in an unlabelled scan is a false positive.
The labelled frames are also split into the first and second half of the run.

Matching: precision/recall at ``--threshold`` use Hungarian matching per scan within ``--radius``;
AP is the VOC all-points area under the precision-recall curve of score-ordered greedy matching
(:mod:`pedsem_ros.evaluation.detection_metrics`).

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
)
from pedsem_ros.perception.detector import (  # noqa: E402
    LaserDetectorParams,
    LaserPersonDetector,
    non_maximum_suppression,
)
from pedsem_ros.perception.leg_classifier import TreeEnsembleClassifier  # noqa: E402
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--data', type=Path, required=True, help='person_following_outdoor_1 directory')
    ap.add_argument('--models', type=Path, default=ROOT / 'models')
    ap.add_argument('--radius', type=float, default=0.5)
    ap.add_argument('--threshold', type=float, default=0.5, help='score threshold of the learned detector')
    args = ap.parse_args()
    seq = load_person_following_benchmark(str(args.data))
    n = len(seq.ranges)
    labelled = np.zeros(n, dtype=bool)
    labelled[seq.gt_frame] = True
    first_half = np.arange(n) < n // 2
    protocols = {'labelled frames': labelled, '  first half': labelled & first_half,
                 '  second half': labelled & ~first_half, 'all frames': np.ones(n, dtype=bool)}
    print(f'{n} scans, {len(seq.gt_xy)} labelled positions in {labelled.sum()} scans; '
          f'label range {np.hypot(*seq.gt_xy.T).min():.2f}-{np.hypot(*seq.gt_xy.T).max():.2f} m')

    model = TreeEnsembleClassifier.load(args.models / 'leg_detector.json')
    learned = LaserPersonDetector(model, LaserDetectorParams())

    def learned_detect(*scan):
        h = learned.detect(*scan)
        return h.xy, h.score

    detectors = {'learned (pedsem_ros)': (learned_detect, args.threshold), 'naive baseline': (naive_detect, 0.7)}
    print(f'\nmatch radius {args.radius} m; P/R at the given threshold (Hungarian), AP (greedy by score), '
          f'and the best-F1 point of the curve')
    print(f"{'detector':22s} {'protocol':16s} {'thr':>5s} {'P':>6s} {'R':>6s} {'AP':>6s} | best F1: "
          f"{'P':>6s} {'R':>6s} {'thr':>6s}   ms/scan")
    for name, (detect, thr) in detectors.items():
        f, xy, s, ms = run(seq, detect)
        for proto, mask in protocols.items():
            k = mask[f]
            g = mask[seq.gt_frame]
            a = (f[k], xy[k], s[k], seq.gt_frame[g], seq.gt_xy[g])
            pr = precision_recall(*a, radius=args.radius, threshold=thr)
            curve = pr_curve(*a, radius=args.radius)
            best = curve.best_f1()
            print(f'{name:22s} {proto:16s} {thr:5.2f} {pr.precision:6.3f} {pr.recall:6.3f} {curve.ap:6.3f} | '
                  f'         {best.precision:6.3f} {best.recall:6.3f} {best.threshold:6.3f}   {ms:.2f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
