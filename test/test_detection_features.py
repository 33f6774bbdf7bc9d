"""Cluster and object features (pedsem_ros.perception.features): known answers and a per-cluster reference."""
from __future__ import annotations

import numpy as np
import pytest

from pedsem_ros.perception.features import (
    CLUSTER_FEATURE_NAMES,
    GROUP_FEATURE_NAMES,
    JUMP_CLIP,
    RADIUS_CLIP,
    cluster_features,
    group_features,
)
from pedsem_ros.perception.segmentation import (
    SegmentationParams,
    merge_layers,
    segment_layered_points,
    segment_ordered_points,
)

F = {name: i for i, name in enumerate(CLUSTER_FEATURE_NAMES)}


def one_cluster(xy: np.ndarray, prev_range: float = np.inf, next_range: float = np.inf):
    seg = segment_ordered_points(xy, np.arange(len(xy)), np.zeros(len(xy), dtype=int),
                                 SegmentationParams(jump_distance=10.0, min_points=1))
    seg.prev_range[:] = prev_range
    seg.next_range[:] = next_range
    return seg


def arc(centre, radius, start, stop, n):
    t = np.linspace(start, stop, n)
    return np.column_stack((centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)))


def test_half_circle_facing_the_sensor():
    # A leg: the near half of a circle of radius 0.06 m centred 2 m ahead.
    xy = arc((2.0, 0.0), 0.06, np.pi / 2, 3 * np.pi / 2, 15)
    f = cluster_features(one_cluster(xy))[0]
    assert f[F['n_points']] == 15
    assert f[F['width']] == pytest.approx(0.12)
    assert f[F['circle_radius']] == pytest.approx(0.06, rel=1e-9)
    assert f[F['circle_residual']] == pytest.approx(0.0, abs=1e-9)
    assert f[F['boundary_length']] == pytest.approx(2 * 14 * 0.06 * np.sin(np.pi / 28), rel=1e-9)
    assert f[F['boundary_regularity']] == pytest.approx(0.0, abs=1e-9)
    assert f[F['mean_turn_angle']] == pytest.approx(np.pi / 14, rel=1e-9)
    assert f[F['sagitta']] > 0.0  # bulges towards the sensor
    centroid = xy.mean(axis=0)
    assert f[F['range']] == pytest.approx(np.hypot(*centroid))
    assert f[F['jump_near']] == JUMP_CLIP and f[F['jump_far']] == JUMP_CLIP


def test_concave_arc_has_negative_sagitta():
    xy = arc((2.0, 0.0), 0.3, -np.pi / 3, np.pi / 3, 20)  # the far side: concave as seen from the sensor
    assert cluster_features(one_cluster(xy))[0, F['sagitta']] < 0.0


def test_straight_line():
    xy = np.column_stack((np.full(10, 3.0), np.linspace(-0.2, 0.2, 10)))
    f = cluster_features(one_cluster(xy))[0]
    assert f[F['line_residual']] == pytest.approx(0.0, abs=1e-12)
    assert f[F['elongation']] == pytest.approx(0.0, abs=1e-9)
    assert f[F['circle_radius']] == RADIUS_CLIP
    assert f[F['mean_turn_angle']] == pytest.approx(0.0, abs=1e-9)
    assert f[F['sagitta']] == pytest.approx(0.0, abs=1e-12)
    assert f[F['width']] == pytest.approx(0.4)


def test_jumps_to_neighbours():
    xy = arc((2.0, 0.0), 0.06, np.pi / 2, 3 * np.pi / 2, 9)
    seg = one_cluster(xy, prev_range=1.0, next_range=5.0)
    f = cluster_features(seg)[0]
    assert f[F['jump_near']] == pytest.approx(1.0 - seg.ranges[0])
    assert f[F['jump_far']] == pytest.approx(min(5.0 - seg.ranges[-1], JUMP_CLIP))


@pytest.mark.parametrize('xy', [np.array([[1.0, 0.0]]), np.array([[1.0, 0.0], [1.0, 0.1]]),
                                np.array([[1.0, 0.0]] * 4)])
def test_degenerate_clusters_have_finite_features(xy):
    f = cluster_features(one_cluster(xy))
    assert np.all(np.isfinite(f))


def reference_features(xy: np.ndarray, prev_range: float, next_range: float) -> np.ndarray:
    """Straightforward per-cluster computation of the same features (loops, lstsq, eigvalsh)."""
    n = len(xy)
    c = xy.mean(axis=0)
    d = xy - c
    cov = d.T @ d / n
    lam = np.linalg.eigvalsh(cov)
    width = np.linalg.norm(xy[-1] - xy[0])
    # Kasa fit: x^2 + y^2 + D x + E y + F = 0 by least squares
    a = np.column_stack((xy, np.ones(n)))
    b = -(xy ** 2).sum(axis=1)
    (dd, ee, ff), *_ = np.linalg.lstsq(a, b, rcond=None)
    centre = np.array([-dd / 2, -ee / 2])
    radius = np.sqrt(max(centre @ centre - ff, 0.0))
    resid = np.sqrt(np.mean((np.linalg.norm(xy - centre, axis=1) - radius) ** 2))
    steps = [np.linalg.norm(xy[i + 1] - xy[i]) for i in range(n - 1)]
    turns = []
    for i in range(1, n - 1):
        u, v = xy[i] - xy[i - 1], xy[i + 1] - xy[i]
        turns.append(abs(np.arctan2(u[0] * v[1] - u[1] * v[0], u @ v)))
    chord = xy[-1] - xy[0]
    normal = np.array([-chord[1], chord[0]]) / width
    side = (c - xy[0]) @ normal
    toward = np.sign(-(xy[0] @ normal)) or 1.0
    r0, r1 = np.linalg.norm(xy[0]), np.linalg.norm(xy[-1])
    jp, jn = min(prev_range - r0, JUMP_CLIP), min(next_range - r1, JUMP_CLIP)
    return np.array([n, width, np.sqrt(np.trace(cov)), np.sqrt(max(lam[0], 0.0)), np.sqrt(max(lam[0], 0) / lam[1]),
                     min(radius, RADIUS_CLIP), resid, sum(steps), np.std(steps), np.mean(turns),
                     side * toward, np.linalg.norm(c), max(min(jp, jn), -JUMP_CLIP), max(max(jp, jn), -JUMP_CLIP)])


def test_vectorised_features_match_the_reference_on_random_clusters():
    rng = np.random.default_rng(11)
    clusters, prev, nxt = [], [], []
    for _ in range(40):
        n = int(rng.integers(4, 30))
        centre = rng.uniform([0.5, -5.0], [8.0, 5.0])
        radius = rng.uniform(0.04, 0.5)
        start = np.arctan2(-centre[1], -centre[0]) - rng.uniform(0.3, 1.5)
        xy = arc(centre, radius, start, start + rng.uniform(0.6, 3.0), n) + rng.normal(0, 0.005, (n, 2))
        clusters.append(xy)
        prev.append(rng.choice([np.inf, rng.uniform(0.5, 10.0)]))
        nxt.append(rng.choice([np.inf, rng.uniform(0.5, 10.0)]))
    xy = np.concatenate(clusters)
    counts = np.array([len(c) for c in clusters])
    # Clusters far apart in beam index so that segmentation keeps them separate.
    beam = np.concatenate([np.arange(c) + 1000 * k for k, c in enumerate(counts)])
    seg = segment_ordered_points(xy, beam, np.zeros(len(xy), dtype=int), SegmentationParams(jump_distance=10.0,
                                                                                           min_points=1))
    np.testing.assert_array_equal(seg.counts, counts)
    seg.prev_range[:] = prev
    seg.next_range[:] = nxt
    got = cluster_features(seg)
    want = np.array([reference_features(c, p, q) for c, p, q in zip(clusters, prev, nxt)])
    well_posed = got[:, F['circle_radius']] < RADIUS_CLIP
    assert well_posed.mean() > 0.8
    np.testing.assert_allclose(got[well_posed], want[well_posed], rtol=1e-6, atol=1e-9)
    assert np.all(np.isfinite(got))


def test_group_features_of_merged_layers():
    # A 0.4 m wide vertical box 10 m ahead, seen by 4 layers at different heights.
    y = np.linspace(-0.2, 0.2, 9)
    pts, ring = [], []
    for layer, z in enumerate([-0.2, -0.07, 0.07, 0.2]):
        pts.append(np.column_stack((np.full(9, 10.0), y, np.full(9, z))))
        ring.append(np.full(9, layer))
    pts, ring = np.concatenate(pts), np.concatenate(ring)
    seg = segment_layered_points(pts, ring, np.arctan(0.05 / 10.0), SegmentationParams(jump_distance=0.2,
                                                                                      min_points=2))
    f = cluster_features(seg)
    group, n = merge_layers(seg, 0.4)
    g, centroids = group_features(seg, f, group, n)
    G = {name: i for i, name in enumerate(GROUP_FEATURE_NAMES)}
    assert n == 1 and g.shape == (1, len(GROUP_FEATURE_NAMES))
    assert g[0, G['n_points']] == 36 and g[0, G['n_layers']] == 4
    assert g[0, G['width']] == pytest.approx(0.4)
    assert g[0, G['depth']] == pytest.approx(0.0, abs=1e-9)
    assert g[0, G['z_extent']] == pytest.approx(0.4)
    assert g[0, G['range']] == pytest.approx(10.0)
    assert g[0, G['layer_offset']] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(centroids[0], [10.0, 0.0, 0.0], atol=1e-12)
