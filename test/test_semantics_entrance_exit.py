"""Entrance/exit: BIC model selection on synthetic clusters, EE objects, the classifier."""
import math

import numpy as np
import pytest
from sklearn.mixture import GaussianMixture

from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.semantics.entrance_exit import (
    EntranceExitClassifier,
    GaussianMixture2D,
    cluster_entrance_exits,
    select_components_bic,
)
from pedsem_ros.semantics.feature_models import CellFeatures


@pytest.mark.parametrize('n_clusters', [1, 3, 5])
def test_bic_selects_the_true_number_of_gaussian_clusters(n_clusters):
    rng = np.random.default_rng(n_clusters)
    centres = rng.uniform(0.0, 60.0, (n_clusters, 2))
    while n_clusters > 1 and min(np.hypot(*(a - b)) for i, a in enumerate(centres) for b in centres[i + 1:]) < 12:
        centres = rng.uniform(0.0, 60.0, (n_clusters, 2))
    points = np.concatenate([rng.normal(c, 1.0, (60, 2)) for c in centres])
    model, bics = select_components_bic(points, 10, 1e-6)
    assert model.n_components == n_clusters
    assert int(np.argmin(bics[np.isfinite(bics)])) + 1 == n_clusters


def test_gaussian_mixture_2d_agrees_with_sklearn():
    rng = np.random.default_rng(4)
    points = np.concatenate([rng.multivariate_normal([0, 0], [[2.0, 0.8], [0.8, 1.0]], 150),
                             rng.multivariate_normal([9, 3], [[0.5, 0.0], [0.0, 3.0]], 100),
                             rng.multivariate_normal([2, 10], [[1.0, -0.5], [-0.5, 1.0]], 80)])
    ours = GaussianMixture2D(3, reg_covar=1e-6, tol=1e-8, max_iter=500, n_init=3).fit(points)
    ref = GaussianMixture(3, covariance_type='full', reg_covar=1e-6, tol=1e-8, max_iter=500, n_init=3,
                          random_state=0).fit(points)
    assert ours.converged_
    assert ours.score(points) == pytest.approx(ref.score(points), abs=1e-6)
    order_ours, order_ref = np.argsort(ours.means_[:, 0]), np.argsort(ref.means_[:, 0])
    np.testing.assert_allclose(ours.means_[order_ours], ref.means_[order_ref], atol=1e-4)
    np.testing.assert_allclose(ours.covariances_[order_ours], ref.covariances_[order_ref], atol=1e-4)
    np.testing.assert_allclose(ours.weights_[order_ours], ref.weights_[order_ref], atol=1e-5)
    assert ours.bic(points) == pytest.approx(ref.bic(points), abs=1e-4)
    # Component labels are a permutation of sklearn's: map each of ours to the reference one.
    to_ref = np.empty(3, dtype=int)
    to_ref[order_ours] = order_ref
    assert np.mean(to_ref[ours.predict(points)] == ref.predict(points)) > 0.999


def test_ee_objects_from_cell_blobs():
    g = GridGeometry(0.5, 120, 80)
    mask = np.zeros(g.shape, dtype=bool)
    truth = [(6.0, 8.0), (30.0, 10.0), (45.0, 32.0), (12.0, 30.0)]
    for x, y in truth:
        r, c = g.world_to_cell(x, y)
        mask[int(r) - 3:int(r) + 3, int(c) - 2:int(c) + 3] = True   # 3 m x 2.5 m blobs
    objects = cluster_entrance_exits(mask, g, max_components=10)
    assert len(objects) == 4
    found = np.array([o.position for o in objects])
    for x, y in truth:
        assert np.min(np.hypot(found[:, 0] - x, found[:, 1] - y)) < 0.5
    assert all(o.n_cells == 30 for o in objects)
    assert all(0.5 < o.radius < 3.0 for o in objects)
    assert [o.index for o in objects] == [0, 1, 2, 3]
    assert cluster_entrance_exits(np.zeros(g.shape, dtype=bool), g) == []
    # Fitting group by group finds the same objects as one mixture over the whole map.
    whole = cluster_entrance_exits(mask, g, max_components=10, group_distance=0.0)
    np.testing.assert_allclose([o.position for o in whole], found, atol=1e-6)
    # Fragments below min_cells are not objects.
    speckled = mask.copy()
    speckled[5, 100] = speckled[70, 10] = True
    assert len(cluster_entrance_exits(speckled, g, max_components=10, min_cells=3)) == 4


def _features(delta, distance, path=True, variance=0.1):
    shape = (1, len(delta))
    return CellFeatures(path=np.full(shape, path), delta=np.asarray(delta, float).reshape(shape),
                        delta_boundary=np.zeros(shape),
                        direction_variance=np.r_[np.full(len(delta) - 1, variance), 1.0].reshape(shape),
                        boundary_distance=np.asarray(distance, float).reshape(shape),
                        road_width=np.full(shape, 7.0), valid=np.ones(shape, dtype=bool), path_ratio=0.2)


def test_ee_classifier_known_answer():
    # Perpendicular flow at the boundary, on the path, low variance; the last cell sets max F_dv = 1.
    features = _features([math.pi / 2, 0.0, math.pi / 2, math.pi / 2], [0.0, 0.0, 2.5, 0.0])
    posterior = EntranceExitClassifier(prior=0.1, epsilon=0.01, radius=2.0, direction_reference='link').posterior(features)[0]
    # Likelihood ratios: path 0.99/0.2, direction (4/pi)/(2/pi) = 2, variance at the map minimum
    # 2 (max - min) / (max - min) = 2, position (2/r)/(1/max(w/2, r)) = 2 * 3.5 / 2 = 3.5.
    ratio = (0.99 / 0.2) * 2.0 * 2.0 * 3.5
    assert posterior[0] == pytest.approx(ratio / 9.0 / (1.0 + ratio / 9.0))
    assert posterior[1] == 0.0          # parallel flow
    assert posterior[2] == 0.0          # beyond the radius
    # The boundary reference uses the other angle (0 here: parallel to the boundary).
    boundary = EntranceExitClassifier(prior=0.1, radius=2.0, direction_reference='boundary').posterior(features)
    assert np.all(boundary == 0.0)
    off_path = EntranceExitClassifier(prior=0.1, radius=2.0, direction_reference='link').posterior(
        _features([math.pi / 2, math.pi / 2], [0.0, 0.0], path=False))[0]
    off_ratio = (0.01 / 0.8) * 2.0 * 2.0 * 3.5   # p(non-PP | EE) / p(non-PP | non-EE) = eps / (1 - k)
    assert off_path[0] == pytest.approx(off_ratio / 9.0 / (1.0 + off_ratio / 9.0))
