"""Centre lines from a road mask: diagonals, corners, curves, rings, roundabouts, crossings."""
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.semantics.centrelines import centreline_links_from_mask, skeleton_graph, zhang_suen_thinning
from pedsem_ros.semantics.road_prior import RoadPriorError, build_road_prior, sample_link

RES = 0.5
WIDTH = 7.0


def _segment_distance(x, y, a, b):
    ab = b - a
    t = np.clip(((x - a[0]) * ab[0] + (y - a[1]) * ab[1]) / (ab @ ab), 0.0, 1.0)
    return np.hypot(x - a[0] - t * ab[0], y - a[1] - t * ab[1])


def _road(polylines, width=WIDTH, geometry=None):
    """Cells whose centre is within width / 2 of any polyline (m)."""
    g = geometry or GridGeometry(RES, 160, 160, 0.0, 0.0)
    x, y = g.cell_centres()
    distance = np.full(g.shape, np.inf)
    for line in polylines:
        line = np.asarray(line, dtype=float)
        for a, b in zip(line[:-1], line[1:]):
            distance = np.minimum(distance, _segment_distance(x, y, a, b))
    return g, distance <= 0.5 * width


def _arc(cx, cy, radius, a0, a1, count=120):
    t = np.linspace(a0, a1, count)
    return np.column_stack([cx + radius * np.cos(t), cy + radius * np.sin(t)])


def _coverage(g, road, links):
    """Largest distance (cells) from a skeleton cell to the nearest link sample."""
    rows, cols = np.nonzero(zhang_suen_thinning(road))
    x, y = g.cell_to_world(rows, cols)
    samples = np.vstack([sample_link(link, 0.25 * RES).xy for link in links])
    distance, _ = cKDTree(samples).query(np.column_stack([x, y]))
    return float(distance.max() / RES)


SHAPES = {
    # name: (polylines, expected link count)
    'diagonal bar': ([[[10, 10], [70, 70]]], 1),
    'L': ([[[10, 10], [60, 10], [60, 70]]], 1),
    'curved arc': ([_arc(40, 40, 30, -0.3, 2.0)], 1),
    'ring': ([_arc(40, 40, 20, 0.0, 2 * math.pi, 240)], 1),
    'plus junction': ([[[5, 40], [75, 40]], [[40, 5], [40, 75]]], 4),
    'diagonal cross': ([[[10, 10], [70, 70]], [[10, 70], [70, 10]]], 4),
    # Four arms and the four quarter rings between them.
    'roundabout': ([_arc(40, 40, 12, 0.0, 2 * math.pi, 240), [[40, 52], [40, 78]], [[40, 28], [40, 2]],
                    [[52, 40], [78, 40]], [[28, 40], [2, 40]]], 8),
}


@pytest.mark.parametrize('name', list(SHAPES))
def test_every_skeleton_cell_is_on_a_link(name):
    polylines, expected = SHAPES[name]
    g, road = _road(polylines)
    links = centreline_links_from_mask(road, g)
    assert len(links) == expected
    assert _coverage(g, road, links) <= 1.1
    for link in links:
        assert link.width == pytest.approx(WIDTH, abs=RES)
    # The links lie on the road surface.
    samples = np.vstack([sample_link(link, RES).xy for link in links])
    rows, cols = g.world_to_cell(samples[:, 0], samples[:, 1])
    assert road[rows, cols].all()


def test_a_45_degree_road_has_a_45_degree_link():
    g, road = _road([[[10, 10], [70, 70]]])
    (link,) = centreline_links_from_mask(road, g)
    tangent = sample_link(link, RES).tangent
    angle = np.degrees(np.arctan2(tangent[:, 1], tangent[:, 0])) % 180.0
    assert np.all(np.abs(angle - 45.0) < 3.0)
    # The whole road gets that direction, not one from an unrelated link.
    prior = build_road_prior(road, g, [link])
    direction = np.degrees(prior.link_direction[road]) % 180.0
    assert np.percentile(np.abs(direction - 45.0), 99) < 3.0


def test_a_ring_is_a_closed_link():
    g, road = _road([_arc(40, 40, 20, 0.0, 2 * math.pi, 240)])
    (link,) = centreline_links_from_mask(road, g)
    assert np.hypot(*(link.points[0] - link.points[-1])) < RES
    radius = np.hypot(link.points[:, 0] - 40.0, link.points[:, 1] - 40.0)
    assert np.all(np.abs(radius - 20.0) < RES)


def test_roundabout_arms_end_on_the_ring():
    polylines, _ = SHAPES['roundabout']
    g, road = _road(polylines)
    links = centreline_links_from_mask(road, g)
    ends = np.vstack([link.points[[0, -1]] for link in links])
    radius = np.hypot(ends[:, 0] - 40.0, ends[:, 1] - 40.0)
    on_ring = np.abs(radius - 12.0) < 2.0
    # Every quarter ring has both ends on the ring, every arm one: 8 + 4 = 12 of 16 ends.
    assert np.count_nonzero(on_ring) == 12


def test_staircase_cells_are_not_junctions():
    skeleton = np.eye(12, dtype=bool) | np.eye(12, k=1, dtype=bool)   # a 2-cell staircase
    _, adjacency = skeleton_graph(skeleton)
    degree = np.diff(adjacency.indptr)
    assert degree.max() == 2 and np.count_nonzero(degree == 1) == 2


def test_spurs_are_pruned_and_a_bump_does_not_split_a_road():
    g, road = _road([[[5, 40], [75, 40]]])
    x, y = g.cell_centres()
    road |= (np.abs(x - 40.0) <= 1.5) & (y > 40.0) & (y <= 45.5)   # a 2 m bump on one kerb
    (link,) = centreline_links_from_mask(road, g)
    assert np.ptp(link.points[:, 1]) < 1.0 and np.ptp(link.points[:, 0]) > 60.0


def test_odd_and_even_widths_and_other_resolutions():
    for resolution, width in [(0.25, 5.0), (0.5, 6.0), (1.0, 12.0)]:
        g = GridGeometry(resolution, int(90 / resolution), int(60 / resolution), -5.0, -5.0)
        g, road = _road([[[0, 10], [80, 40]]], width=width, geometry=g)
        (link,) = centreline_links_from_mask(road, g)
        assert link.width == pytest.approx(width, abs=resolution)


def test_a_mask_without_a_centre_line_is_a_clear_error():
    g = GridGeometry(RES, 20, 20)
    road = np.zeros(g.shape, dtype=bool)
    road[5, 5] = True
    with pytest.raises(RoadPriorError, match='too thin or small'):
        centreline_links_from_mask(road, g)


def test_a_road_cut_by_the_grid_border_keeps_its_direction():
    """A 45-degree road leaving the grid at both ends: thinning bends into the cut corners, trimmed."""
    g = GridGeometry(RES, 120, 80)
    g, road = _road([[[-20, -20], [80, 80]]], geometry=g)
    (link,) = centreline_links_from_mask(road, g)
    tangent = sample_link(link, RES).tangent
    angle = np.degrees(np.arctan2(tangent[:, 1], tangent[:, 0])) % 180.0
    assert np.all(np.abs(angle - 45.0) < 3.0)
    assert np.hypot(*(link.points[-1] - link.points[0])) > 40.0 * math.sqrt(2) - 2 * WIDTH


def test_a_hole_in_a_junction_does_not_add_links():
    """A 2 m island in the middle of a plus junction is filled: the links of the plain junction."""
    g, plain = _road(SHAPES['plus junction'][0])
    x, y = g.cell_centres()
    road = plain & (np.hypot(x - 40.0, y - 40.0) > 1.0)
    links = centreline_links_from_mask(road, g)
    assert len(links) == 4 and _coverage(g, plain, links) <= 1.1
    # Kept when holes that small are to be kept.
    assert len(centreline_links_from_mask(road, g, max_hole_area=1.0)) > 4
