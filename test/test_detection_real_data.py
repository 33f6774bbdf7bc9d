"""The shipped leg detector on real laser data (leg_tracker, Leigh et al. 2015): reading, and accuracy held out."""
from __future__ import annotations

import numpy as np
import pytest

from pedsem_ros.evaluation.detection_metrics import load_person_following_benchmark, pr_curve, precision_recall
from pedsem_ros.perception.detector import LaserDetectorParams, LaserPersonDetector
from pedsem_ros.perception.leg_classifier import TreeEnsembleClassifier
from pedsem_ros.perception.train_detector import label_clusters, read_leg_bag
from test_detection_classifier import MODELS


def test_leg_training_bags_are_read_with_their_labels(shared_data):
    bag = shared_data / 'laser' / 'leg_training_scans' / 'positive_2_extracted.bag'
    if not bag.exists():
        pytest.skip(f'{bag} not found')
    scans = read_leg_bag(bag)
    assert len(scans) == 83
    assert sum(len(s.legs) for s in scans) == 116
    s = scans[0]
    assert s.ranges.shape == (768,) and s.range_max == pytest.approx(11.0)
    # every labelled leg is the centroid of a cluster of its scan
    from pedsem_ros.perception.segmentation import SegmentationParams, segment_scan
    seg = segment_scan(s.ranges, s.angle_min, s.angle_increment, s.range_min, s.range_max,
                       SegmentationParams(jump_distance=0.13, min_points=3))
    labels = label_clusters(seg.centroids(), s.legs, positive_radius=0.05)
    assert (labels == 1).sum() == len(s.legs)


def test_outdoor_scans_detection_accuracy(shared_data):
    directory = shared_data / 'laser' / 'person_following_outdoor_1'
    if not (directory / 'person_following_outdoor_1_scans.npz').exists():
        pytest.skip(f'{directory} not found')
    seq = load_person_following_benchmark(str(directory))
    assert len(seq.ranges) == 7170 and len(seq.gt_xy) == 6179
    # A subset for speed: every sixth labelled scan (1,030 of 6,179); the full run is bench/
    frames = seq.labelled_frames[::6]
    det = LaserPersonDetector(TreeEnsembleClassifier.load(MODELS / 'leg_detector.json'), LaserDetectorParams())
    f, xy, s = [], [], []
    for k in frames:
        h = det.detect(seq.ranges[k], seq.angle_min, seq.angle_increment, seq.range_min, seq.range_max)
        f.append(np.full(len(h), k))
        xy.append(h.xy)
        s.append(h.score)
    f, xy, s = np.concatenate(f), np.concatenate(xy), np.concatenate(s)
    keep = np.isin(seq.gt_frame, frames)
    args = (f, xy, s, seq.gt_frame[keep], seq.gt_xy[keep])
    curve = pr_curve(*args, radius=0.5)
    pr = precision_recall(*args, radius=0.5, threshold=0.5)
    # The naive width-and-pairing detector reaches AP 0.67-0.70 here; the learned one must do clearly better.
    assert curve.ap >= 0.85
    assert pr.precision >= 0.8 and pr.recall >= 0.8
