"""Track classification into moving / static / noisy (paper III-B)."""
import math

import numpy as np
import pytest

from pedsem_ros.activity.track_classification import TrackClass, TrackClassifier, track_features
from pedsem_ros.core.tracks import Track

DT = 0.2


def walker(track_id=1, n=40, speed=1.3, heading=0.3, rng=None, noise=0.0):
    t = np.arange(n) * DT
    v = np.tile([speed * math.cos(heading), speed * math.sin(heading)], (n, 1))
    xy = np.array([5.0, -2.0]) + t[:, None] * v
    if rng is not None:
        xy = xy + rng.normal(0.0, noise, xy.shape)
    return Track(track_id, 100.0 + t, xy, v)


def test_features_of_a_straight_walk_are_known():
    f = track_features([walker(n=41)])[0]
    assert f['n_points'] == 41
    assert f['duration'] == pytest.approx(8.0)
    assert f['net_displacement'] == pytest.approx(1.3 * 8.0)
    assert f['path_length'] == pytest.approx(1.3 * 8.0)
    assert f['straightness'] == pytest.approx(1.0)
    assert f['median_speed'] == pytest.approx(1.3)
    assert f['speed_iqr'] == pytest.approx(0.0, abs=1e-12)
    assert f['heading_change_rate'] == pytest.approx(0.0, abs=1e-12)
    assert f['implausible_fraction'] == 0.0


def test_heading_change_rate_wraps_around_pi():
    # Headings alternating between +179 deg and -179 deg turn by 2 deg per step, not 358 deg.
    n = 11
    headings = np.where(np.arange(n) % 2 == 0, math.radians(179.0), math.radians(-179.0))
    v = 1.2 * np.column_stack([np.cos(headings), np.sin(headings)])
    t = np.arange(n) * DT
    track = Track(3, t, np.cumsum(v * DT, axis=0), v)
    f = track_features([track])[0]
    assert f['heading_change_rate'] == pytest.approx((n - 1) * math.radians(2.0) / f['duration'])


def test_quantiles_are_per_track():
    slow = walker(1, n=20, speed=0.5)
    fast = walker(2, n=31, speed=2.0)
    feats = track_features([slow, fast])
    np.testing.assert_allclose(feats['median_speed'], [0.5, 2.0])
    np.testing.assert_array_equal(feats['track_id'], [1, 2])


def test_classes_of_typical_tracks():
    rng = np.random.default_rng(0)
    moving = walker(1, rng=rng, noise=0.03)
    n = 60
    t = np.arange(n) * DT
    stander = Track(2, t, np.array([3.0, 3.0]) + rng.normal(0, 0.05, (n, 2)), rng.normal(0, 0.1, (n, 2)))
    short = walker(3, n=8)                                     # 1.4 s
    jumpy = walker(4, n=40)
    jumpy.xy[::4] += 3.0                                       # localisation jumps
    angles = rng.uniform(-math.pi, math.pi, n)
    v = 1.0 * np.column_stack([np.cos(angles), np.sin(angles)])
    erratic = Track(5, t, np.cumsum(v * DT, axis=0), v)        # random walk of headings
    drifting = Track(6, t, np.column_stack([0.15 * t, 0 * t]), np.tile([0.15, 0.0], (n, 1)))  # 1.8 m at 0.15 m/s
    labels = TrackClassifier().predict([moving, stander, short, jumpy, erratic, drifting])
    assert list(labels) == [TrackClass.MOVING, TrackClass.STATIC, TrackClass.NOISY, TrackClass.NOISY,
                            TrackClass.NOISY, TrackClass.NOISY]


def test_thresholds_are_parameters():
    track = walker(n=12)                                       # 2.2 s long
    assert TrackClassifier().predict([track])[0] == TrackClass.NOISY
    assert TrackClassifier(min_duration=2.0).predict([track])[0] == TrackClass.MOVING
    slow = walker(n=40, speed=0.4)
    assert TrackClassifier().predict([slow])[0] == TrackClass.MOVING
    assert TrackClassifier(moving_min_median_speed=0.5).predict([slow])[0] == TrackClass.NOISY


def test_empty_and_single_point_tracks():
    assert TrackClassifier().predict([]).shape == (0,)
    empty = Track(9, np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2)))
    single = Track(10, [1.0], [[0.0, 0.0]], [[1.0, 0.0]])
    feats = track_features([empty, single])
    assert feats['n_points'].tolist() == [0, 1]
    assert feats['path_length'].tolist() == [0.0, 0.0]
    assert list(TrackClassifier().predict([empty, single])) == [TrackClass.NOISY, TrackClass.NOISY]
