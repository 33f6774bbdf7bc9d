"""Known-answer tests of the CLEAR-MOT and identity measures (pedsem_ros.evaluation.tracking_metrics)."""
import math

import numpy as np
import pytest

from pedsem_ros.evaluation.tracking_metrics import Frame, evaluate_mot


def _frame(gt: dict, hyp: dict) -> Frame:
    return Frame(list(gt), np.array(list(gt.values()), dtype=float).reshape(-1, 2),
                 list(hyp), np.array(list(hyp.values()), dtype=float).reshape(-1, 2))


def test_hand_computed_sequence_with_swap_false_positive_and_misses():
    frames = [
        _frame({1: (0, 0), 2: (5, 0)}, {10: (0.1, 0), 20: (5.1, 0)}),
        _frame({1: (1, 0), 2: (6, 0)}, {10: (1, 0.2), 20: (6, 0), 30: (10, 10)}),
        _frame({1: (2, 0), 2: (7, 0)}, {20: (2, 0.1), 10: (7, 0.1)}),   # the two hypotheses swap
        _frame({1: (3, 0), 2: (8, 0)}, {20: (3, 0)}),                    # gt 2 missed
        _frame({1: (4, 0)}, {}),                                         # gt 1 missed
    ]
    r = evaluate_mot(frames, threshold=0.5)
    assert (r.num_gt, r.num_hyp, r.matches) == (9, 8, 7)
    assert (r.false_positives, r.misses, r.id_switches) == (1, 2, 2)
    assert r.fragmentations == 2
    assert r.mota == pytest.approx(1 - 5 / 9)
    assert r.motp == pytest.approx(0.6 / 7)
    # best identity assignment {1->10, 2->20} coincides in 4 frames
    assert (r.idtp, r.idfp, r.idfn) == (4, 4, 5)
    assert r.idf1 == pytest.approx(8 / 17)
    assert r.idp == pytest.approx(0.5) and r.idr == pytest.approx(4 / 9)
    assert (r.gt_tracks, r.hyp_tracks) == (2, 3)


def test_existing_correspondence_is_kept_even_if_another_hypothesis_is_closer():
    frames = [
        _frame({1: (0, 0)}, {7: (0.0, 0)}),
        _frame({1: (1, 0)}, {7: (1.4, 0), 8: (1.0, 0)}),
    ]
    r = evaluate_mot(frames, threshold=0.5)
    assert r.id_switches == 0
    assert r.false_positives == 1
    assert r.motp == pytest.approx(0.2)


def test_switch_counted_against_last_match_across_a_gap():
    frames = [
        _frame({1: (0, 0)}, {7: (0, 0)}),
        _frame({1: (1, 0)}, {}),
        _frame({1: (2, 0)}, {8: (2, 0)}),
        _frame({1: (3, 0)}, {8: (3, 0)}),
    ]
    r = evaluate_mot(frames, threshold=0.5)
    assert r.id_switches == 1 and r.misses == 1 and r.fragmentations == 1
    assert r.mota == pytest.approx(1 - 2 / 4)
    assert r.idtp == 2 and r.idf1 == pytest.approx(4 / 7)


def test_perfect_tracking_scores_one():
    rng = np.random.default_rng(3)
    frames = []
    for _k in range(20):
        xy = rng.uniform(-10, 10, size=(4, 2))
        frames.append(Frame([1, 2, 3, 4], xy, [11, 12, 13, 14], xy))
    r = evaluate_mot(frames, threshold=0.3)
    assert r.mota == 1.0 and r.idf1 == 1.0 and r.motp == 0.0 and r.id_switches == 0


def test_threshold_and_empty_inputs():
    with pytest.raises(ValueError):
        evaluate_mot([], threshold=0.0)
    r = evaluate_mot([_frame({}, {3: (0, 0)})], threshold=1.0)
    assert r.false_positives == 1 and math.isnan(r.mota)
    with pytest.raises(ValueError):
        Frame([1, 1], np.zeros((2, 2)), [], np.zeros((0, 2)))


def test_pair_frames_by_stamp_and_completed_track_errors():
    from pedsem_ros.core.tracks import Track
    from pedsem_ros.evaluation.track_errors import completed_track_errors
    from pedsem_ros.evaluation.tracking_metrics import pair_frames_by_stamp
    gt = [(0.1 * k, np.array([1, 2]), np.array([[0.1 * k, 0.0], [0.0, 5.0]])) for k in range(10)]
    hyp = [(0.1 * k + 0.001, np.array([7]), np.array([[0.1 * k, 0.2]])) for k in range(0, 10, 2)]
    hyp.append((5.0, np.array([7]), np.array([[0.0, 0.0]])))          # no ground truth near 5 s
    frames = pair_frames_by_stamp(gt, hyp, max_offset=0.005)
    assert len(frames) == 5 and all(list(f.gt_ids) == [1, 2] for f in frames)
    r = evaluate_mot(frames, threshold=0.5)
    assert r.matches == 5 and r.misses == 5 and r.motp == pytest.approx(0.2)
    # a track that follows person 1 at 0.2 m, then wanders to person 2 for its last two points
    t = 0.1 * np.arange(8)
    xy = np.column_stack([t, np.full(8, 0.2)])
    xy[6:] = [[0.1, 4.9], [0.1, 4.9]]
    res = completed_track_errors([Track(3, t, xy, np.zeros((8, 2)))], gt, threshold=1.0)
    assert list(res.matched_person) == [1]
    assert res.purity[0] == pytest.approx(6 / 8)
    assert res.per_track_median[0] == pytest.approx(0.2, abs=1e-9)
    assert res.errors.max() > 4.0 and res.unmatched_points == 0
    assert res.summary()['points'] == 8
