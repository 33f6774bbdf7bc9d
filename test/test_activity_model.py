"""End-to-end activity model: tracks -> classification -> clustering -> three GPs -> activity layers."""
import math

import numpy as np
import pytest

from pedsem_ros.activity.activity_model import ACTIVITY_LAYERS, ActivityModel, ActivityModelError, training_tuples
from pedsem_ros.activity.circular import abs_angle_difference, axial_angle_difference
from pedsem_ros.activity.clustering import CLUSTER_A
from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.core.tracks import Track

threadpoolctl = pytest.importorskip('threadpoolctl')
DT = 0.4


def corridor_tracks(seed=0, n_each=12, east_west_one_way=False):
    """Pedestrians both ways along an east-west corridor (y = 10; eastbound only if
    ``east_west_one_way``) and a north-south one (x = 30)."""
    rng = np.random.default_rng(seed)
    tracks = []
    for _k in range(n_each):
        for sign in (1.0, -1.0):
            n = 30
            t = np.arange(n) * DT
            x = (2.0 if sign > 0 else 38.0) + sign * 1.3 * t + rng.uniform(-1, 1)
            xy = np.column_stack([x, 10.0 + rng.normal(0, 0.3) + 0 * t]) + rng.normal(0, 0.05, (n, 2))
            v = np.tile([sign * 1.3, 0.0], (n, 1)) + rng.normal(0, 0.1, (n, 2))
            if sign > 0 or not east_west_one_way:
                tracks.append(Track(len(tracks), 1000.0 * len(tracks) + t, xy, v))
            y = (12.0 if sign > 0 else 38.0) + sign * 1.1 * t + rng.uniform(-1, 1)
            xy = np.column_stack([30.0 + rng.normal(0, 0.3) + 0 * t, y]) + rng.normal(0, 0.05, (n, 2))
            v = np.tile([0.0, sign * 1.1], (n, 1)) + rng.normal(0, 0.1, (n, 2))
            tracks.append(Track(len(tracks), 1000.0 * len(tracks) + t, xy, v))
    n = 40
    for _k in range(3):   # standing people and clutter
        t = np.arange(n) * DT
        tracks.append(Track(len(tracks), t, np.array([20.0, 20.0]) + rng.normal(0, 0.05, (n, 2)),
                            rng.normal(0, 0.05, (n, 2))))
        tracks.append(Track(len(tracks), t[:5], rng.uniform(0, 40, (5, 2)), rng.normal(0, 2, (5, 2))))
    return tracks


@pytest.fixture(scope='module')
def fitted():
    tracks = corridor_tracks()
    with threadpoolctl.threadpool_limits(1, 'blas'):
        model = ActivityModel(gp_params={'max_hyper_points': 800}).fit(tracks)
    return tracks, model


def test_training_tuples_turn_cluster_b():
    a = Track(0, [0.0, 1.0], [[0, 0], [1, 0]], [[1.0, 0.5], [1.0, 0.5]])
    b = Track(1, [0.0, 1.0], [[0, 1], [1, 1]], [[-1.0, 0.0], [-2.0, 0.0]])
    X, targets = training_tuples([a, b], np.array([0, 1]))
    np.testing.assert_allclose(targets['vx'], [1.0, 1.0, 1.0, 2.0])
    np.testing.assert_allclose(targets['vy'], [0.5, 0.5, 0.0, 0.0])
    np.testing.assert_allclose(targets['speed'], [math.hypot(1, 0.5)] * 2 + [1.0, 2.0])
    assert X.shape == (4, 2)


def test_classification_and_clusters(fitted):
    tracks, model = fitted
    summary = model.summary()
    assert summary['tracks_total'] == len(tracks)
    assert summary['moving'] == 48 and summary['static'] == 3 and summary['noisy'] == 3
    assert summary['cluster_a'] + summary['cluster_b'] == 48
    assert summary['tuples'] == 48 * 30
    assert set(summary['hyperparameters']) == {'speed', 'vx', 'vy'}
    # Bidirectional: on each corridor, the two directions are in different clusters.
    moving = model.moving_tracks_
    for axis in (0, 1):
        on = [k for k, t in enumerate(moving) if abs(np.mean(t.v[:, axis])) > 0.5]
        signs = np.array([np.sign(np.mean(moving[k].v[:, axis])) for k in on])
        labels = model.clusters_[on]
        assert len(set(labels[signs > 0])) == 1 and len(set(labels[signs < 0])) == 1
        assert labels[signs > 0][0] != labels[signs < 0][0]


def test_layers_follow_the_flows(fitted):
    tracks, model = fitted
    geometry = GridGeometry(0.5, 100, 100, -5.0, -5.0)
    with threadpoolctl.threadpool_limits(1, 'blas'):
        grid = model.predict_layers(geometry)
    assert grid.layer_names == list(ACTIVITY_LAYERS)
    assert all(grid[name].dtype == np.float32 and grid[name].shape == geometry.shape for name in ACTIVITY_LAYERS)
    # The cluster-A direction of the east-west corridor, sampled on it.
    moving = model.moving_tracks_
    east_west = [k for k, t in enumerate(moving) if abs(np.mean(t.v[:, 0])) > 0.5]
    a_east = np.mean([np.sign(np.mean(moving[k].v[:, 0])) for k in east_west if model.clusters_[k] == CLUSTER_A])
    expected = 0.0 if a_east > 0 else math.pi
    xs = np.arange(8.0, 25.0, 1.0)
    direction = grid.sample('direction_mean', xs, np.full(xs.size, 10.0))
    assert np.all(np.degrees(abs_angle_difference(direction, expected)) < 10.0)
    # North-south corridor: the direction is along the corridor (either way).
    ys = np.arange(18.0, 32.0, 1.0)
    direction = grid.sample('direction_mean', np.full(ys.size, 30.0), ys)
    assert np.all(np.degrees(axial_angle_difference(direction, math.pi / 2)) < 10.0)
    speed = grid.sample('speed_mean', xs, np.full(xs.size, 10.0))
    assert np.all(np.abs(speed - 1.3) < 0.15)
    assert np.all(grid.sample('observed', xs, np.full(xs.size, 10.0)) == 1.0)
    assert np.all(grid.sample('direction_var', xs, np.full(xs.size, 10.0)) < 0.05)
    # Every eastbound track crosses the column x = 10 m within the corridor's rows.
    row0, col = geometry.world_to_cell(10.0, 8.0)
    row1, _ = geometry.world_to_cell(10.0, 12.0)
    assert grid['track_count'][int(row0):int(row1) + 1, int(col)].sum() >= 12
    # Far from every track (> 6 length scales of the velocity GPs): zero mean, the prior
    # variance, unobserved. (The speed GP learns a long length scale on a constant-speed field.)
    corner = (slice(90, 100), slice(0, 10))
    for target in ('vx', 'vy'):
        prior = model.gps_[target].hyperparameters_.signal_std ** 2
        assert model.gps_[target].hyperparameters_.length_scale < 5.0
        assert np.all(grid[f'{target}_mean'][corner] == 0.0)
        np.testing.assert_allclose(grid[f'{target}_var'][corner], prior, rtol=1e-6)
    assert np.all(grid['observed'][corner] == 0.0)
    assert np.all(grid['track_count'][corner] == 0.0)
    assert np.all(grid['direction_var'][corner] == 1.0)


def test_predict_points_agrees_with_the_grid(fitted):
    _, model = fitted
    geometry = GridGeometry(0.5, 20, 20, 5.0, 5.0)
    with threadpoolctl.threadpool_limits(1, 'blas'):
        grid = model.predict_layers(geometry)
        points = model.predict_points(geometry.cell_centres_flat())
    for name in ('speed_mean', 'vx_mean', 'vy_var', 'direction_var'):
        np.testing.assert_allclose(points[name].reshape(geometry.shape), grid[name], atol=2e-5)


def test_travel_sense_layers_and_the_signed_direction_of_one_way_flow():
    tracks = corridor_tracks(seed=3, east_west_one_way=True)
    with threadpoolctl.threadpool_limits(1, 'blas'):
        model = ActivityModel(gp_params={'max_hyper_points': 800}).fit(tracks)
        geometry = GridGeometry(0.5, 100, 100, -5.0, -5.0)
        grid = model.predict_layers(geometry)
        xs = np.arange(5.0, 16.0, 1.0)        # the eastbound tracks cover x = 2..17.6 m
        on = model.predict_points(np.column_stack([xs, np.full(xs.size, 10.0)]))
        far = model.predict_points(np.array([[0.0, 40.0]]))
    assert model.summary()['travel_sense_bandwidth'] > 0
    assert np.all(np.abs(on['p_a_mean'] - 0.5) > 0.3)            # one-way: one sense dominates
    assert np.all(np.degrees(abs_angle_difference(on['dominant_direction'], 0.0)) < 10.0)   # east
    assert far['p_a_mean'][0] == pytest.approx(0.5) and np.isnan(far['dominant_direction'][0])
    assert far['p_a_var'][0] > 5 * on['p_a_var'].max()
    np.testing.assert_allclose(grid.sample('p_a_mean', xs, np.full(xs.size, 10.0)), on['p_a_mean'], atol=0.02)
    assert np.all((grid['p_a_mean'] >= 0) & (grid['p_a_mean'] <= 1) & (grid['p_a_var'] > 0))


def test_no_moving_track_is_an_error():
    t = np.arange(40) * DT
    standing = Track(0, t, np.zeros((40, 2)) + 0.01 * np.sin(t)[:, None], np.zeros((40, 2)))
    with pytest.raises(ActivityModelError):
        ActivityModel().fit([standing])
    with pytest.raises(ActivityModelError):
        ActivityModel().fit([])
