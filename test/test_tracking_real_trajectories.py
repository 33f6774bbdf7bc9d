"""The tracker on real pedestrian motion (UCY zara01 trajectories as noisy detections), and the loader."""
import numpy as np
import pytest

from pedsem_ros.evaluation.tracking_data import load_obsmat
from pedsem_ros.evaluation.tracking_metrics import evaluate_mot, frames_from_states
from pedsem_ros.perception.tracking import MultiTargetTracker


def test_load_obsmat_fills_gaps_and_keeps_off_grid_frames(tmp_path):
    path = tmp_path / 'obsmat.txt'
    rows = [[10, 1, 0.0, 0, 0.0, 0, 0, 0], [20, 1, 0.5, 0, 0.0, 0, 0, 0], [20, 2, 3.0, 0, 1.0, 0, 0, 0],
            [50, 2, 3.0, 0, 2.0, 0, 0, 0], [65, 3, 9.0, 0, 9.0, 0, 0, 0]]
    np.savetxt(path, rows)
    t, samples = load_obsmat(path)
    np.testing.assert_allclose(t, [0.0, 0.4, 0.8, 1.2, 1.6, 2.2])   # 65 is off the 10-frame grid
    assert [list(ids) for ids, _ in samples] == [[1], [1, 2], [], [], [2], [3]]
    np.testing.assert_allclose(samples[1][1], [[0.5, 0.0], [3.0, 1.0]])


def test_tracker_on_real_crowd_motion(shared_data):
    path = shared_data / 'tracks' / 'ucy_zara01' / 'obsmat.txt'
    if not path.exists():
        pytest.skip(f'{path} not found')
    t, samples = load_obsmat(path)
    rng = np.random.default_rng(0)
    trk = MultiTargetTracker(tentative_max_coast_time=0.9, max_coast_time=1.6)   # 2.5 Hz input
    gt, states = [], []
    for k, (ids, xy) in enumerate(samples):
        seen = rng.random(len(ids)) < 0.9
        z = xy[seen] + rng.normal(0.0, 0.05, (int(seen.sum()), 2))
        states.append(trk.step(t[k], z))
        gt.append((ids, xy))
    r = evaluate_mot(frames_from_states(gt, states), threshold=0.5)
    # 148 people, groups walking side by side; measured 0.85 / 0.92 / 3 switches (docs/perception_tracking.md)
    assert r.gt_tracks == 148
    assert r.mota > 0.8 and r.idf1 > 0.88 and r.id_switches <= 10
    assert r.motp < 0.08
