"""Jump-distance segmentation of scans and layered point clouds (pedsem_ros.perception.segmentation)."""
from __future__ import annotations

import numpy as np
import pytest

from pedsem_ros.perception.segmentation import (
    ScanError,
    SegmentationParams,
    merge_layers,
    segment_layered_points,
    segment_ordered_points,
    segment_scan,
    valid_return_mask,
)

INC = np.deg2rad(0.5)


def scan_with_objects(n_beams: int = 181, background: float = np.inf) -> np.ndarray:
    """A scan over [-45, 45] deg with two flat objects at 2 m (beams 40-49 and 120-134)."""
    r = np.full(n_beams, background, dtype=np.float64)
    r[40:50] = 2.0
    r[120:135] = 3.0
    return r


def test_two_objects_two_clusters_with_counts_and_source_beams():
    seg = segment_scan(scan_with_objects(), -np.pi / 4, INC, 0.05, 30.0, SegmentationParams())
    assert seg.n_clusters == 2
    np.testing.assert_array_equal(seg.counts, [10, 15])
    np.testing.assert_array_equal(seg.source_index[seg.starts], [40, 120])
    # ranges of the points equal the input ranges
    np.testing.assert_allclose(seg.ranges[:10], 2.0)
    # nothing around them: neighbours are missing (inf)
    assert np.all(np.isinf(seg.prev_range)) and np.all(np.isinf(seg.next_range))


@pytest.mark.parametrize('bad', [np.nan, np.inf, -np.inf, 0.0, 30.0, 45.0, 0.01, -1.0])
def test_invalid_returns_are_dropped_not_raised(bad):
    r = scan_with_objects()
    r[45] = bad  # one bad beam inside the first object: still one cluster (max_beam_gap 2)
    seg = segment_scan(r, -np.pi / 4, INC, 0.05, 30.0, SegmentationParams())
    assert seg.n_clusters == 2
    assert seg.counts[0] == 9
    assert np.all(np.isfinite(seg.xy))


def test_a_run_of_invalid_beams_splits_the_cluster():
    r = scan_with_objects()
    r[44:47] = np.nan  # 3 missing beams > max_beam_gap - 1
    seg = segment_scan(r, -np.pi / 4, INC, 0.05, 30.0, SegmentationParams(max_beam_gap=2))
    assert seg.n_clusters == 3
    seg = segment_scan(r, -np.pi / 4, INC, 0.05, 30.0, SegmentationParams(max_beam_gap=4))
    assert seg.n_clusters == 2


def test_valid_return_mask():
    r = np.array([np.nan, np.inf, 0.0, 0.04, 0.05, 1.0, 29.99, 30.0, 31.0])
    np.testing.assert_array_equal(valid_return_mask(r, 0.05, 30.0),
                                  [False, False, False, False, True, True, True, False, False])


@pytest.mark.parametrize('ranges', [np.zeros(0), np.full(100, np.nan), np.full(100, np.inf), np.zeros(100)])
def test_empty_and_all_invalid_scans_give_no_clusters(ranges):
    seg = segment_scan(ranges, -1.0, 0.01, 0.05, 30.0)
    assert seg.n_clusters == 0
    assert seg.xy.shape == (0, 2)
    assert seg.centroids().shape == (0, 2)


@pytest.mark.parametrize('kwargs', [dict(angle_min=np.nan), dict(angle_increment=0.0),
                                    dict(angle_increment=np.inf), dict(range_max=np.nan),
                                    dict(range_min=5.0, range_max=1.0)])
def test_bad_scan_geometry_raises(kwargs):
    args = dict(angle_min=-1.0, angle_increment=0.01, range_min=0.05, range_max=30.0)
    args.update(kwargs)
    with pytest.raises(ScanError):
        segment_scan(np.ones(10), **args)
    with pytest.raises(ScanError):
        segment_scan(np.ones((2, 10)), -1.0, 0.01, 0.05, 30.0)


def test_jump_distance_and_range_growth():
    # Two surfaces 0.1 m apart in range at 10 m: joined by a 0.13 m threshold ...
    # (0.1 deg beams: 0.017 m between returns on each surface, 0.101 m across the step).
    inc = np.deg2rad(0.1)
    r = np.full(60, np.inf)
    r[10:20] = 10.0
    r[20:30] = 10.1
    seg = segment_scan(r, 0.0, inc, 0.05, 30.0, SegmentationParams(jump_distance=0.13))
    assert seg.n_clusters == 1
    seg = segment_scan(r, 0.0, inc, 0.05, 30.0, SegmentationParams(jump_distance=0.05))
    assert seg.n_clusters == 2
    # ... and the range-proportional term joins them again: 0.05 + 0.01 * 10 = 0.15 m
    seg = segment_scan(r, 0.0, inc, 0.05, 30.0, SegmentationParams(jump_distance=0.05, jump_distance_per_m=0.01))
    assert seg.n_clusters == 1


def test_min_and_max_points_filter():
    r = np.full(200, np.inf)
    r[10:12] = 2.0          # 2 points
    r[50:60] = 2.0          # 10 points
    r[100:190] = 2.0        # 90 points (a wall)
    seg = segment_scan(r, -0.5, INC, 0.05, 30.0, SegmentationParams(min_points=3, max_points=50))
    np.testing.assert_array_equal(seg.counts, [10])
    np.testing.assert_array_equal(seg.starts, [0])


def test_negative_angle_increment_gives_mirror_clusters():
    r = scan_with_objects()
    a = segment_scan(r, -np.pi / 4, INC, 0.05, 30.0)
    b = segment_scan(r[::-1], np.pi / 4, -INC, 0.05, 30.0)
    np.testing.assert_allclose(np.sort(a.centroids()[:, 1]), np.sort(b.centroids()[:, 1]), atol=1e-9)
    np.testing.assert_array_equal(np.sort(a.counts), np.sort(b.counts))
    # source indices still point at the input beams
    np.testing.assert_allclose(b.ranges, r[::-1][b.source_index])


def test_full_turn_scan_joins_the_cluster_across_the_seam():
    n = 720
    inc = 2 * np.pi / n
    r = np.full(n, np.inf)
    r[:5] = 2.0
    r[-5:] = 2.0
    r[300:310] = 4.0
    seg = segment_scan(r, -np.pi, inc, 0.05, 30.0)
    assert seg.n_clusters == 2
    assert sorted(seg.counts.tolist()) == [10, 10]
    # The seam cluster lies around angle +-pi (x < 0) and is contiguous in the point arrays.
    seam = int(np.argmin(seg.centroids()[:, 0]))
    s, c = seg.starts[seam], seg.counts[seam]
    np.testing.assert_array_equal(np.sort(seg.source_index[s:s + c]), [0, 1, 2, 3, 4, 715, 716, 717, 718, 719])


def test_neighbour_ranges_tell_foreground_from_occluded():
    r = np.full(100, 5.0)   # a wall at 5 m
    r[40:50] = 2.0          # an object in front of it
    seg = segment_scan(r, -0.5, INC, 0.05, 30.0, SegmentationParams(max_points=80))
    obj = int(np.argmin(np.abs(seg.centroids()[:, 1] - 2.0 * np.sin(-0.5 + 45 * INC))))
    assert seg.prev_range[obj] == pytest.approx(5.0) and seg.next_range[obj] == pytest.approx(5.0)


def test_unsorted_points_are_rejected():
    xy = np.array([[1.0, 0.0], [1.0, 0.01]])
    with pytest.raises(ScanError):
        segment_ordered_points(xy, np.array([3, 2]), np.zeros(2, dtype=int), SegmentationParams(min_points=1))
    with pytest.raises(ScanError):
        segment_ordered_points(np.array([[np.nan, 0.0]]), np.array([0]), np.array([0]), SegmentationParams())


def layered_box(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Four layers seeing two objects (at y=0 and y=3 m) and, on layer 0 only, a third."""
    pts, ring = [], []
    az = np.deg2rad(np.arange(-20.0, 20.0, 0.25))
    for layer, pitch in enumerate(np.deg2rad([-1.2, -0.4, 0.4, 1.2])):
        r = np.full(az.size, np.inf)
        obj1 = np.abs(10.0 * np.tan(az)) < 0.2
        obj2 = np.abs(10.0 * np.tan(az) - 3.0) < 0.25
        r[obj1] = 10.0 / np.cos(az[obj1])
        r[obj2] = 10.0 / np.cos(az[obj2])
        if layer == 0:
            obj3 = np.abs(10.0 * np.tan(az) + 2.0) < 0.2
            r[obj3] = 8.0
        ok = np.isfinite(r)
        p = np.column_stack((r * np.cos(pitch) * np.cos(az), r * np.cos(pitch) * np.sin(az),
                             r * np.sin(pitch) * np.ones_like(az)))[ok]
        pts.append(p)
        ring.append(np.full(p.shape[0], layer))
    pts, ring = np.concatenate(pts), np.concatenate(ring)
    perm = rng.permutation(pts.shape[0])  # unorganised cloud
    return pts[perm], ring[perm]


def test_layered_points_segment_per_layer_and_merge_across_layers():
    rng = np.random.default_rng(3)
    pts, ring = layered_box(rng)
    params = SegmentationParams(jump_distance=0.2, jump_distance_per_m=0.01, min_points=2)
    seg = segment_layered_points(pts, ring, np.deg2rad(0.25), params)
    assert seg.n_clusters == 2 * 4 + 1
    # source_index maps every kept point to its input row
    np.testing.assert_allclose(seg.xy, pts[seg.source_index, :2])
    np.testing.assert_array_equal(seg.layer, ring[seg.source_index])
    group, n_groups = merge_layers(seg, 0.4)
    assert n_groups == 3
    sizes = np.sort(np.bincount(group))
    np.testing.assert_array_equal(sizes, [1, 4, 4])
    # clusters of one layer are never merged with each other
    for g in range(n_groups):
        layers = seg.cluster_layers()[group == g]
        assert len(np.unique(layers)) == layers.size


def test_layered_points_drop_nonfinite_and_duplicates():
    rng = np.random.default_rng(4)
    pts, ring = layered_box(rng)
    bad = pts.copy()
    bad[::7] = np.nan
    seg_bad = segment_layered_points(np.vstack((bad, pts[:5])), np.concatenate((ring, ring[:5])),
                                     np.deg2rad(0.25), SegmentationParams(jump_distance=0.2, min_points=1))
    assert np.all(np.isfinite(seg_bad.xy))
    keys = seg_bad.layer * 100000 + seg_bad.beam
    assert np.unique(keys).size == keys.size
    with pytest.raises(ScanError):
        segment_layered_points(pts[:, :2], ring, 0.01, SegmentationParams())
    empty = segment_layered_points(np.zeros((0, 3)), np.zeros(0), 0.01, SegmentationParams())
    assert empty.n_clusters == 0
    assert merge_layers(empty, 0.4) == (pytest.approx(np.zeros(0)), 0)


@pytest.mark.parametrize('kwargs', [dict(jump_distance=0.0), dict(jump_distance_per_m=-0.1),
                                    dict(max_beam_gap=0), dict(min_points=0), dict(max_points=-1)])
def test_bad_parameters_raise(kwargs):
    with pytest.raises(ValueError):
        SegmentationParams(**kwargs)
