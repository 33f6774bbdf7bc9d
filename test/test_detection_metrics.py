"""Detection precision/recall/AP at a match radius (pedsem_ros.evaluation.detection_metrics)."""
from __future__ import annotations

import numpy as np
import pytest

from pedsem_ros.evaluation.detection_metrics import (
    average_precision_from_curve,
    match_greedy,
    match_hungarian,
    pr_curve,
    precision_recall,
)


def test_hungarian_beats_greedy_on_a_crossed_assignment():
    gt = np.array([[0.0, 0.0], [0.8, 0.0]])
    det = np.array([[0.35, 0.0], [-0.3, 0.0]])
    score = np.array([0.9, 0.5])
    # Greedy: the best detection takes the nearest truth (the first), the second finds nothing.
    np.testing.assert_array_equal(match_greedy(det, score, gt, 0.5), [0, -1])
    # Hungarian: both match (0.35 -> second truth at 0.45 m, -0.3 -> first at 0.3 m).
    rows, cols = match_hungarian(det, gt, 0.5)
    assert sorted(zip(rows.tolist(), cols.tolist())) == [(0, 1), (1, 0)]
    pr = precision_recall(np.zeros(2), det, score, np.zeros(2), gt, radius=0.5, threshold=0.0)
    assert (pr.tp, pr.fp, pr.fn) == (2, 0, 0)


def test_hungarian_prefers_shorter_distances_among_maximal_matchings():
    gt = np.array([[0.0, 0.0], [1.0, 0.0]])
    det = np.array([[0.1, 0.0], [0.9, 0.0]])
    rows, cols = match_hungarian(det, gt, 2.0)
    assert sorted(zip(rows.tolist(), cols.tolist())) == [(0, 0), (1, 1)]


def test_precision_recall_known_counts_and_threshold():
    # frame 0: one truth, a hit and a miss; frame 1: one truth, no detection; frame 2: a false alarm.
    det_frame = np.array([0, 0, 2])
    det_xy = np.array([[1.0, 0.1], [3.0, 0.0], [5.0, 5.0]])
    score = np.array([0.9, 0.4, 0.7])
    gt_frame = np.array([0, 1])
    gt_xy = np.array([[1.0, 0.0], [2.0, 2.0]])
    pr = precision_recall(det_frame, det_xy, score, gt_frame, gt_xy, radius=0.5, threshold=0.5)
    assert (pr.tp, pr.fp, pr.fn) == (1, 1, 1)
    assert pr.precision == pytest.approx(0.5) and pr.recall == pytest.approx(0.5)
    pr = precision_recall(det_frame, det_xy, score, gt_frame, gt_xy, radius=0.05, threshold=0.0)
    assert (pr.tp, pr.fp, pr.fn) == (0, 3, 2)
    # the same position in another frame never matches
    pr = precision_recall(np.array([1]), np.array([[1.0, 0.0]]), np.array([1.0]), np.array([0]),
                          np.array([[1.0, 0.0]]), radius=0.5)
    assert pr.tp == 0


def test_ap_known_answers():
    gt_frame = np.arange(4)
    gt_xy = np.zeros((4, 2))
    # perfect: all four found, nothing else
    curve = pr_curve(np.arange(4), np.zeros((4, 2)), np.array([0.9, 0.8, 0.7, 0.6]), gt_frame, gt_xy)
    assert curve.ap == pytest.approx(1.0)
    # nothing found
    curve = pr_curve(np.arange(4), np.full((4, 2), 9.0), np.ones(4), gt_frame, gt_xy)
    assert curve.ap == 0.0
    # ranking: TP, FP, TP, then two truths never found -> precision 1, 1/2, 2/3 at recall 1/4, 1/4, 1/2
    det_frame = np.array([0, 0, 1])
    det_xy = np.array([[0.0, 0.0], [4.0, 0.0], [0.1, 0.0]])
    curve = pr_curve(det_frame, det_xy, np.array([0.9, 0.8, 0.7]), gt_frame, gt_xy)
    np.testing.assert_allclose(curve.precision, [1.0, 0.5, 2 / 3])
    np.testing.assert_allclose(curve.recall, [0.25, 0.25, 0.5])
    # all-points interpolation: 0.25 * 1 + 0.25 * 2/3
    assert curve.ap == pytest.approx(0.25 + 0.25 * 2 / 3)
    best = curve.best_f1()
    assert best.tp == 2 and best.fp == 1 and best.threshold == pytest.approx(0.7)


def test_ap_is_invariant_to_frame_order_and_bounded():
    rng = np.random.default_rng(5)
    n_frames = 50
    gt_frame = np.repeat(np.arange(n_frames), 2)
    gt_xy = rng.uniform(-5, 5, (gt_frame.size, 2))
    det_frame = np.concatenate((gt_frame, rng.integers(0, n_frames, 40)))
    det_xy = np.concatenate((gt_xy + rng.normal(0, 0.2, gt_xy.shape), rng.uniform(-5, 5, (40, 2))))
    score = rng.random(det_frame.size)
    a = pr_curve(det_frame, det_xy, score, gt_frame, gt_xy).ap
    perm = rng.permutation(det_frame.size)
    b = pr_curve(det_frame[perm], det_xy[perm], score[perm], gt_frame, gt_xy).ap
    assert a == pytest.approx(b)
    assert 0.0 < a < 1.0
    # a larger radius can only help
    assert pr_curve(det_frame, det_xy, score, gt_frame, gt_xy, radius=1.0).ap >= a


def test_average_precision_from_curve_envelope():
    # precision dips then rises: the envelope takes the later maximum
    assert average_precision_from_curve(np.array([1.0, 0.5, 0.8]), np.array([0.2, 0.2, 0.6])) == pytest.approx(
        0.2 * 1.0 + 0.4 * 0.8)
    assert average_precision_from_curve(np.zeros(0), np.zeros(0)) == 0.0


def test_bad_inputs_raise():
    with pytest.raises(ValueError):
        precision_recall(np.zeros(2), np.zeros((3, 2)), np.zeros(2), np.zeros(1), np.zeros((1, 2)))
    with pytest.raises(ValueError):
        pr_curve(np.zeros(1), np.array([[np.nan, 0.0]]), np.zeros(1), np.zeros(1), np.zeros((1, 2)))


def test_range_bands_count_people_and_detections_in_their_own_band():
    from pedsem_ros.evaluation.detection_metrics import range_bands
    # frame 0: people at 1 m (found) and 3 m (missed); frame 1: a person at 3.9 m found by a
    # detection at 4.1 m (the next band); frame 2: a false alarm at 7 m, and a detection below the threshold at 1 m.
    gt_frame = np.array([0, 0, 1])
    gt_xy = np.array([[1.0, 0.0], [0.0, 3.0], [3.9, 0.0]])
    det_frame = np.array([0, 1, 2, 2])
    det_xy = np.array([[1.1, 0.0], [4.1, 0.0], [0.0, -7.0], [1.0, 0.0]])
    score = np.array([0.9, 0.8, 0.7, 0.2])
    bands = range_bands(det_frame, det_xy, score, gt_frame, gt_xy, edges=[0.0, 2.0, 4.0, 6.0, 8.0], radius=0.5,
                        threshold=0.5)
    got = [(b.low, b.high, b.n_gt, b.gt_found, b.n_det, b.det_true) for b in bands]
    assert got == [(0.0, 2.0, 1, 1, 1, 1), (2.0, 4.0, 2, 1, 0, 0), (4.0, 6.0, 0, 0, 1, 1), (6.0, 8.0, 0, 0, 1, 0)]
    assert bands[1].recall == 0.5 and bands[3].precision == 0.0
    assert np.isnan(bands[2].recall) and np.isnan(bands[1].precision)
    # Summed over bands that hold everything, the counts are those of precision_recall.
    pr = precision_recall(det_frame, det_xy, score, gt_frame, gt_xy, radius=0.5, threshold=0.5)
    assert sum(b.gt_found for b in bands) == pr.tp == sum(b.det_true for b in bands)
    assert sum(b.n_det for b in bands) == pr.tp + pr.fp
    with pytest.raises(ValueError, match='increasing'):
        range_bands(det_frame, det_xy, score, gt_frame, gt_xy, edges=[2.0, 1.0])
