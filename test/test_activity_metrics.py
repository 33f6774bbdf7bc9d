"""Activity-learning metrics: confusion matrices, clustering errors, calibration, the histogram baseline."""
import math

import numpy as np
import pytest

from pedsem_ros.core.tracks import Track
from pedsem_ros.evaluation.activity_metrics import (
    CellHistogramBaseline,
    best_flip_error,
    bidirectional_logpdf,
    calibration,
    classification_scores,
    confusion_matrix,
    gaussian_logpdf_2d,
    load_obsmat_tracks,
    local_clustering_error,
    split_tracks,
)


def test_confusion_matrix_and_scores():
    cm = confusion_matrix([0, 0, 1, 2, 2, 2], [0, 2, 1, 2, 2, 0])
    assert cm.tolist() == [[1, 0, 1], [0, 1, 0], [1, 0, 2]]
    scores = classification_scores(cm)
    assert scores['accuracy'] == pytest.approx(4 / 6)
    assert scores['recall'] == pytest.approx([0.5, 1.0, 2 / 3])


def test_best_flip_error_is_invariant_to_cluster_names():
    groups = np.array([0, 0, 1, 1, 0, -1])
    assert best_flip_error(np.array([1, 1, 0, 0, 1, 0]), groups) == 0.0
    assert best_flip_error(np.array([0, 1, 1, 1, 0, 0]), groups) == pytest.approx(1 / 5)
    # Per stratum, each may be flipped independently.
    strata = np.array([0, 0, 1, 1, 1, 1])
    assert best_flip_error(np.array([0, 0, 0, 0, 1, 1]), groups, strata) == 0.0


def lane(track_id, y, direction):
    t = np.arange(20) * 0.4
    return Track(track_id, t, np.column_stack([direction * t + 5.0, np.full(20, y)]), np.tile([direction, 0.0], (20, 1)))


def test_local_clustering_error():
    tracks = [lane(0, 0.0, 1), lane(1, 0.5, 1), lane(2, 1.0, -1), lane(3, 1.5, -1), lane(4, 20.0, 1)]
    groups = np.array([0, 0, 1, 1, 0])
    strata = np.zeros(5, dtype=np.int64)
    error, scored = local_clustering_error(tracks, np.array([1, 1, 0, 0, 0]), groups, strata)
    assert (error, scored) == (0.0, 4)            # the far track has no neighbour; flips are fine
    error, _ = local_clustering_error(tracks, np.array([1, 0, 0, 0, 0]), groups, strata)
    assert error == pytest.approx(1 / 4)           # track 1 disagrees with all three neighbours


def test_calibration_of_standard_normal_samples():
    z = np.random.default_rng(0).normal(size=200_000)
    c = calibration(z)
    assert c['within_1'] == pytest.approx(0.6827, abs=0.005)
    assert c['within_2'] == pytest.approx(0.9545, abs=0.003)
    assert abs(c['mean']) < 0.01 and c['std'] == pytest.approx(1.0, abs=0.01)


def test_gaussian_and_bidirectional_densities():
    v = np.array([[1.0, 0.5]])
    mean = np.array([[1.0, 0.0]])
    var = np.array([[0.25, 0.5]])
    expected = -0.5 * (0.25 / 0.5 + math.log(2 * math.pi * 0.25) + math.log(2 * math.pi * 0.5))
    assert gaussian_logpdf_2d(v, mean, var)[0] == pytest.approx(expected)
    assert bidirectional_logpdf(v, mean, var)[0] == pytest.approx(bidirectional_logpdf(-v, mean, var)[0])


def test_histogram_density_integrates_to_one():
    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 3, (500, 2))
    v = rng.normal(0, 0.8, (500, 2))
    baseline = CellHistogramBaseline().fit(xy, v)
    # Integrate the density of one cell over velocities up to the last speed edge.
    grid = np.linspace(-3.0, 3.0, 601)
    vx, vy = np.meshgrid(grid, grid)
    vel = np.column_stack([vx.ravel(), vy.ravel()])
    inside = np.hypot(vel[:, 0], vel[:, 1]) < 3.0
    density = np.exp(baseline.logpdf(np.full((inside.sum(), 2), 0.5), vel[inside]))
    assert density.sum() * (grid[1] - grid[0]) ** 2 == pytest.approx(1.0, abs=0.01)
    assert baseline.modal_direction(np.array([[0.5, 0.5]])).shape == (1,)


def test_obsmat_loader_and_split(shared_data):
    path = shared_data / 'tracks' / 'ucy_zara01' / 'obsmat.txt'
    if not path.exists():
        pytest.skip(f'{path} not found')
    tracks = load_obsmat_tracks(path)
    assert len(tracks) > 100
    dt = np.concatenate([np.diff(t.t) for t in tracks])
    assert np.median(dt) == pytest.approx(0.4)
    # The annotated velocities agree with the position differences.
    t = max(tracks, key=len)
    step = np.diff(t.xy, axis=0) / np.diff(t.t)[:, None]
    assert np.median(np.hypot(*(step - t.v[1:]).T)) < 0.3
    train, held = split_tracks(tracks, 5, 0)
    assert len(train) + len(held) == len(tracks) and len(held) == math.ceil(len(tracks) / 5)
