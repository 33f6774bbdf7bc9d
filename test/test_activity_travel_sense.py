"""Travel-sense weights: the local share p_A of cluster-A flow and the weighted velocity density."""
import math

import numpy as np
import pytest

from pedsem_ros.activity.clustering import CLUSTER_A, CLUSTER_B
from pedsem_ros.activity.travel_sense import (
    TravelSense,
    TravelSenseError,
    cluster_senses,
    dominant_direction,
    path_lengths,
    weighted_bidirectional_logpdf,
)
from pedsem_ros.core.tracks import Track


def _straight(track_id, start, velocity, n=40, t0=0.0, dt=0.4, jitter=0.0, rng=None):
    t = t0 + dt * np.arange(n)
    xy = np.asarray(start, float) + np.outer(t - t0, velocity)
    if jitter:
        xy = xy + rng.normal(0.0, jitter, xy.shape)
    return Track(track_id, t, xy, np.tile(velocity, (n, 1)))


def _corridor(n_tracks, share_a, seed, y0=0.0):
    """Tracks along x in a 2 m wide corridor, ``share_a`` of them going east in cluster A."""
    rng = np.random.default_rng(seed)
    tracks, clusters = [], []
    for k in range(n_tracks):
        east = rng.random() < share_a
        start = (0.0, y0 + rng.uniform(-1, 1)) if east else (20.0, y0 + rng.uniform(-1, 1))
        tracks.append(_straight(k, start, (1.3 if east else -1.3, 0.0), n=38, t0=10.0 * k))
        clusters.append(CLUSTER_A if east else CLUSTER_B)
    return tracks, np.array(clusters)


def test_path_lengths_sum_to_the_track_length():
    track = _straight(0, (0, 0), (1.0, 0.5), n=11)
    assert path_lengths(track).sum() == pytest.approx(10 * 0.4 * math.hypot(1.0, 0.5))
    assert path_lengths(_straight(0, (0, 0), (1, 0), n=1)).tolist() == [0.0]


def test_effective_counts_count_tracks_not_tuples():
    # 12 parallel tracks through (10, 0) within +-0.1 m; sampling rate must not matter.
    tracks = [_straight(k, (0.0, 0.02 * (k - 6)), (1.3, 0.0), n=40 if k % 2 else 160, dt=0.4 if k % 2 else 0.1)
              for k in range(12)]
    model = TravelSense(bandwidth=1.0, saturation=math.inf, prior_count=1.0).fit(tracks, cluster_senses(tracks, np.full(12, CLUSTER_A)))
    counts = model.effective_counts(np.array([[10.0, 0.0]]))
    assert counts[0, 0] == pytest.approx(12.0, rel=0.03)
    assert counts[0, 1] == 0.0


def test_one_way_flow_gives_p_a_near_one_and_half_far_away():
    tracks, clusters = _corridor(60, 1.0, seed=1)
    model = TravelSense().fit(tracks, cluster_senses(tracks, clusters))
    mean, var = model.predict(np.array([[10.0, 0.0], [10.0, 200.0]]))
    assert mean[0] > 0.9 and var[0] < 0.01
    assert mean[1] == pytest.approx(0.5)
    assert var[1] == pytest.approx(0.25 / (2 * model.prior_count_ + 1)) and var[1] > 10 * var[0]


def test_one_way_flow_of_cluster_b_gives_p_a_near_zero():
    tracks, clusters = _corridor(60, 0.0, seed=2)
    mean, _ = TravelSense().fit(tracks, cluster_senses(tracks, clusters)).predict(np.array([[10.0, 0.0]]))
    assert mean[0] < 0.1


def test_two_corridors_with_opposite_senses_are_told_apart():
    east, c_east = _corridor(40, 1.0, seed=3, y0=0.0)
    west, c_west = _corridor(40, 0.0, seed=4, y0=30.0)
    for k, t in enumerate(west):
        t.track_id = 100 + k
    model = TravelSense().fit(east + west, cluster_senses(east + west, np.r_[c_east, c_west]))
    mean, _ = model.predict(np.array([[10.0, 0.0], [10.0, 30.0], [10.0, 15.0]]))
    assert mean[0] > 0.85 and mean[1] < 0.15
    assert mean[2] == pytest.approx(0.5, abs=0.05)


def test_balanced_two_way_flow_stays_near_half():
    tracks, clusters = _corridor(80, 0.5, seed=5)
    mean, _ = TravelSense().fit(tracks, cluster_senses(tracks, clusters)).predict(np.array([[10.0, 0.0]]))
    assert mean[0] == pytest.approx(0.5, abs=0.12)


def test_grid_prediction_matches_points():
    from pedsem_ros.core.grid import GridGeometry
    tracks, clusters = _corridor(30, 0.8, seed=6)
    model = TravelSense().fit(tracks, cluster_senses(tracks, clusters))
    geometry = GridGeometry(resolution=0.5, width=50, height=20, origin_x=-2.0, origin_y=-5.0)
    mean, var = model.predict_grid(geometry, band_rows=7)
    xy = geometry.cell_centres_flat()
    m, v = model.predict(xy)
    np.testing.assert_allclose(mean.ravel(), m)
    np.testing.assert_allclose(var.ravel(), v)


def test_bad_input_gives_a_clear_error():
    with pytest.raises(TravelSenseError, match='no track'):
        TravelSense().fit([], np.zeros(0))
    tracks, clusters = _corridor(5, 1.0, seed=7)
    with pytest.raises(TravelSenseError, match='cluster labels'):
        cluster_senses(tracks, clusters[:-1])
    with pytest.raises(TravelSenseError, match='senses'):
        TravelSense().fit(tracks, np.ones(3, bool))
    with pytest.raises(TravelSenseError, match='saturation'):
        TravelSense(saturation=0.0).fit(tracks, cluster_senses(tracks, clusters))


@pytest.mark.parametrize('p_a', [0.0, 0.3, 0.5, 1.0])
def test_weighted_density_integrates_to_one(p_a):
    g = np.linspace(-4, 4, 401)
    vx, vy = np.meshgrid(g, g)
    v = np.column_stack([vx.ravel(), vy.ravel()])
    n = len(v)
    dens = np.exp(weighted_bidirectional_logpdf(v, np.tile([1.2, 0.4], (n, 1)), np.tile([0.09, 0.16], (n, 1)),
                                                np.full(n, p_a)))
    assert dens.sum() * (g[1] - g[0]) ** 2 == pytest.approx(1.0, abs=1e-6)


def test_weighted_density_known_answers():
    from pedsem_ros.evaluation.activity_metrics import bidirectional_logpdf, gaussian_logpdf_2d
    rng = np.random.default_rng(8)
    v, mean = rng.normal(size=(50, 2)), rng.normal(size=(50, 2))
    var = rng.uniform(0.05, 0.5, (50, 2))
    np.testing.assert_allclose(weighted_bidirectional_logpdf(v, mean, var, np.full(50, 0.5)),
                               bidirectional_logpdf(v, mean, var))
    np.testing.assert_allclose(weighted_bidirectional_logpdf(v, mean, var, np.ones(50)),
                               gaussian_logpdf_2d(v, mean, var))
    np.testing.assert_allclose(weighted_bidirectional_logpdf(v, mean, var, np.zeros(50)),
                               gaussian_logpdf_2d(v, -mean, var))


def test_dominant_direction_rule():
    direction = np.array([0.5, 0.5, 0.5, 3.0, math.pi])
    p_a = np.array([0.9, 0.5, 0.1, 0.15, 0.8])
    out = dominant_direction(direction, p_a)
    assert out[0] == pytest.approx(0.5)
    assert np.isnan(out[1])
    assert out[2] == pytest.approx(0.5 - math.pi)
    assert out[3] == pytest.approx(3.0 - math.pi)
    assert out[4] == pytest.approx(math.pi)


def test_a_sense_that_flips_between_time_blocks_stays_near_half():
    """Place y=0: the sense flips with every time block; place y=30: always cluster A."""
    rng = np.random.default_rng(9)
    tracks, clusters = [], []
    for k in range(100):
        block = k // 20
        for y0, east in ((0.0, block % 2 == 0), (30.0, True)):
            start = (0.0, y0 + rng.uniform(-1, 1)) if east else (20.0, y0 + rng.uniform(-1, 1))
            tracks.append(_straight(len(tracks), start, (1.3 if east else -1.3, 0.0), n=38, t0=10.0 * k))
            clusters.append(CLUSTER_A if east else CLUSTER_B)
    model = TravelSense().fit(tracks, cluster_senses(tracks, np.array(clusters)))
    (flipping, steady), (var_flipping, var_steady) = model.predict(np.array([[10.0, 0.0], [10.0, 30.0]]))
    assert steady > 0.85
    assert flipping == pytest.approx(0.5, abs=0.15)
    assert var_flipping > var_steady
    assert model.n_blocks_ == 5
