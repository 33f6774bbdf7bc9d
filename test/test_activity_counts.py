"""Distinct-track counts per cell: exact polyline rasterisation."""
import numpy as np

from pedsem_ros.activity.track_counts import polyline_cells, track_counts
from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.core.tracks import Track

GEO = GridGeometry(1.0, 6, 5, 0.0, 0.0)


def flat(row, col):
    return row * GEO.width + col


def sampled_cells(xy, geometry, per_segment=20000):
    t = np.linspace(0.0, 1.0, per_segment)
    pts = np.concatenate([a + t[:, None] * (b - a) for a, b in zip(xy[:-1], xy[1:])])
    row, col = geometry.world_to_cell(pts[:, 0], pts[:, 1])
    inside = geometry.in_bounds(row, col)
    return np.unique(row[inside] * geometry.width + col[inside])


def test_horizontal_and_vertical_segments():
    cells = polyline_cells(np.array([[0.5, 2.5], [3.5, 2.5], [3.5, 0.2]]), GEO)
    expected = [flat(2, c) for c in range(4)] + [flat(1, 3), flat(0, 3)]
    assert cells.tolist() == sorted(expected)


def test_corner_touch_does_not_count():
    cells = polyline_cells(np.array([[0.25, 0.25], [1.75, 1.75]]), GEO)
    assert cells.tolist() == [flat(0, 0), flat(1, 1)]


def test_matches_dense_sampling_on_random_polylines():
    rng = np.random.default_rng(0)
    geometry = GridGeometry(0.5, 40, 30, -3.0, 2.0)
    for _ in range(20):
        xy = np.cumsum(rng.normal(0, 1.5, (12, 2)), axis=0) + [7.0, 9.0]
        assert np.array_equal(polyline_cells(xy, geometry), sampled_cells(xy, geometry))


def test_each_track_counts_once_per_cell():
    t = np.arange(50) * 0.2
    standing = Track(1, t, np.full((50, 2), 2.5) + np.random.default_rng(1).normal(0, 0.05, (50, 2)),
                     np.zeros((50, 2)))
    walker = Track(2, t[:6], np.column_stack([np.linspace(0.5, 5.5, 6), np.full(6, 2.5)]), np.ones((6, 2)))
    counts = track_counts([standing, walker], GEO)
    assert counts.dtype == np.float32 and counts.shape == GEO.shape
    assert counts[2, 2] == 2.0                   # both tracks, each once
    assert counts[2, 0] == 1.0 and counts[2, 5] == 1.0
    assert counts.sum() == 6 + len(polyline_cells(standing.xy, GEO))
    single = Track(3, [0.0], [[4.5, 4.5]], [[0.0, 0.0]])
    assert track_counts([single], GEO)[4, 4] == 1.0


def test_points_outside_the_grid_are_ignored():
    outside = Track(4, [0.0, 1.0], [[-5.0, -5.0], [-4.0, -5.0]], np.zeros((2, 2)))
    crossing = Track(5, [0.0, 1.0], [[-2.0, 0.5], [1.5, 0.5]], np.zeros((2, 2)))
    counts = track_counts([outside, crossing], GEO)
    assert counts.sum() == 2.0 and counts[0, 0] == 1.0 and counts[0, 1] == 1.0
    assert track_counts([], GEO).sum() == 0.0
