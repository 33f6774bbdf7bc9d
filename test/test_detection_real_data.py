"""The shipped leg detector on real laser data (leg_tracker, Leigh et al. 2015): reading, and accuracy held out."""
from __future__ import annotations

import numpy as np
import pytest

from pedsem_ros.evaluation.detection_metrics import load_person_following_benchmark, pr_curve, precision_recall
from pedsem_ros.perception.detector import LaserDetectorParams, LaserPersonDetector
from pedsem_ros.perception.leg_classifier import TreeEnsembleClassifier
from pedsem_ros.perception.train_detector import label_clusters, read_leg_bag
from test_detection_classifier import MODELS


def _detect_frames(det, seq, frames):
    """Hypotheses of ``det`` on the scans ``frames`` of ``seq``: ``(frame, xy, score)`` arrays."""
    f, xy, s = [], [], []
    for k in frames:
        h = det.detect(seq.ranges[k], seq.angle_min, seq.angle_increment, seq.range_min, seq.range_max)
        f.append(np.full(len(h), k))
        xy.append(h.xy)
        s.append(h.score)
    return np.concatenate(f), np.concatenate(xy), np.concatenate(s)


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
    f, xy, s = _detect_frames(det, seq, frames)
    keep = np.isin(seq.gt_frame, frames)
    args = (f, xy, s, seq.gt_frame[keep], seq.gt_xy[keep])
    curve = pr_curve(*args, radius=0.5)
    pr = precision_recall(*args, radius=0.5, threshold=0.5)
    # The naive width-and-pairing detector reaches AP 0.67-0.70 here; the learned one must do clearly better.
    assert curve.ap >= 0.85
    assert pr.precision >= 0.8 and pr.recall >= 0.8


def _outdoor(shared_data):
    directory = shared_data / 'laser' / 'person_following_outdoor_1'
    if not (directory / 'person_following_outdoor_1_scans.npz').exists():
        pytest.skip(f'{directory} not found')
    return directory, load_person_following_benchmark(str(directory))


def test_the_best_f1_threshold_is_near_0_5_on_held_out_time_blocks(shared_data):
    from pedsem_ros.perception.calibrate_detector import time_block_split

    _, seq = _outdoor(shared_data)
    model = TreeEnsembleClassifier.load(MODELS / 'leg_detector.json')
    assert model.calibration is not None, 'the shipped leg model is calibrated'
    held_out = ~time_block_split(seq.stamp, model.calibration.info['block_seconds'])
    frames = seq.labelled_frames[held_out[seq.labelled_frames]][::3]  # a third of the held-out scans, for speed
    det = LaserPersonDetector(model, LaserDetectorParams())
    keep = np.isin(seq.gt_frame, frames)
    args = (*_detect_frames(det, seq, frames), seq.gt_frame[keep], seq.gt_xy[keep])
    best = pr_curve(*args, radius=0.5).best_f1()
    at_half = precision_recall(*args, radius=0.5, threshold=0.5)
    assert abs(best.threshold - 0.5) <= 0.1
    assert at_half.f1 >= best.f1 - 0.01, 'the default threshold is (within 0.01 F1) the best operating point'
    assert at_half.precision >= 0.9 and at_half.recall >= 0.8


def test_the_shipped_calibration_is_what_the_script_fits_on_the_calibration_blocks(shared_data, tmp_path):
    from pedsem_ros.perception.calibrate_detector import calibrate_model_file

    directory, seq = _outdoor(shared_data)
    shipped = TreeEnsembleClassifier.load(MODELS / 'leg_detector.json').calibration
    path, cal = calibrate_model_file(MODELS / 'leg_detector.json', directory, tmp_path / 'leg.json',
                                     block_seconds=shipped.info['block_seconds'])
    np.testing.assert_allclose(cal.slope, shipped.slope, rtol=1e-9)
    np.testing.assert_allclose(cal.intercept, shipped.intercept, rtol=1e-9)
    assert cal.f1_log_odds == pytest.approx(shipped.f1_log_odds, rel=1e-9)
    # Fitted on about half of the labelled scans; the others are the held-out ones.
    n = len(seq.labelled_frames)
    assert cal.info['labelled_scans'] + cal.info['held_out_labelled_scans'] == n
    assert 0.4 * n < cal.info['labelled_scans'] < 0.6 * n
    assert TreeEnsembleClassifier.load(path).calibration.slope == cal.slope
