"""Road prior: boundary distance, nearest-link direction, local width, file loading and validation."""
import math

import numpy as np
import pytest
import yaml

from pedsem_ros.core.grid import OCC_FREE, OCC_OCCUPIED, GridGeometry, save_map_server
from pedsem_ros.semantics.centrelines import centreline_links_from_mask, zhang_suen_thinning
from pedsem_ros.semantics.road_prior import (
    DegenerateLinkError,
    EmptyRoadMaskError,
    GeometryMismatchError,
    RoadLink,
    RoadPriorError,
    build_road_prior,
    load_road_links,
    load_road_prior,
    road_mask_from_occupancy,
    sample_link,
    save_road_links,
    unsigned_boundary_distance,
)


def _junction(resolution=0.5):
    g = GridGeometry(resolution, 160, 100, -10.0, -20.0)
    x, y = g.cell_centres()
    road = (np.abs(y - 5.0) <= 3.5) | ((np.abs(x - 30.0) <= 3.0) & (y >= 5.0))
    links = [RoadLink('main', 7.0, [[-10.0, 5.0], [30.0, 5.0], [70.0, 5.0]]),
             RoadLink('side', 6.0, [[30.0, 5.0], [30.0, 30.0]])]
    return g, road, links


def test_unsigned_boundary_distance_on_both_sides():
    g = GridGeometry(0.5, 4, 20)
    road = np.zeros(g.shape, dtype=bool)
    road[8:12, :] = True  # y in [4, 6]
    distance = unsigned_boundary_distance(road, g.resolution)
    _, y = g.cell_centres()
    expected = np.minimum(np.abs(y - 4.0), np.abs(y - 6.0))
    np.testing.assert_allclose(distance[:, 0], expected[:, 0], atol=1e-6)
    with pytest.raises(EmptyRoadMaskError):
        unsigned_boundary_distance(np.ones((3, 3), dtype=bool), 1.0)


def test_junction_prior_direction_width_and_distance():
    g, road, links = _junction()
    prior = build_road_prior(road, g, links)

    def at(x, y):
        r, c = g.world_to_cell(x, y)
        return int(r), int(c)

    r, c = at(50.0, 6.0)                      # on the main road
    assert prior.link_direction[r, c] == pytest.approx(0.0, abs=1e-3)
    assert prior.road_width[r, c] == pytest.approx(7.0, abs=0.5)
    assert prior.boundary_distance[r, c] == pytest.approx(2.25, abs=1e-6)
    r, c = at(31.0, 20.0)                     # on the side road
    assert abs(prior.link_direction[r, c]) == pytest.approx(math.pi / 2, abs=1e-3)
    assert prior.road_width[r, c] == pytest.approx(6.0, abs=0.5)
    r, c = at(30.2, 0.2)                      # across the main road from the junction: main road
    assert prior.link_direction[r, c] == pytest.approx(0.0, abs=1e-3)
    assert prior.link_index[r, c] == 0
    r, c = at(50.0, -5.0)                     # off the road, 6.5 m below the edge
    assert prior.boundary_distance[r, c] == pytest.approx(6.5, abs=0.3)
    assert prior.link_distance[r, c] == pytest.approx(10.0, abs=0.5)


def test_curved_link_direction_follows_the_spline():
    link = RoadLink('arc', 6.0, [[10 * math.cos(a), 10 * math.sin(a)] for a in np.linspace(0, math.pi / 2, 6)])
    samples = sample_link(link, 0.1)
    assert np.max(np.diff(samples.arc_length)) <= 0.1
    assert samples.arc_length[-1] == pytest.approx(10 * math.pi / 2, rel=2e-3)
    # On a circle the tangent is perpendicular to the radius.
    radial = samples.xy / np.linalg.norm(samples.xy, axis=1, keepdims=True)
    assert np.max(np.abs(np.sum(radial * samples.tangent, axis=1))) < 0.02


def test_degenerate_links_are_rejected():
    with pytest.raises(DegenerateLinkError):
        sample_link(RoadLink('dup', 5.0, [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]), 0.5)
    with pytest.raises(DegenerateLinkError):
        RoadLink('nan', 5.0, [[0.0, 0.0], [np.nan, 1.0]])
    with pytest.raises(DegenerateLinkError):
        RoadLink('width', 0.0, [[0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(DegenerateLinkError):
        RoadLink('shape', 5.0, [0.0, 1.0, 2.0])
    # Consecutive duplicates are dropped, the rest still fits.
    samples = sample_link(RoadLink('ok', 5.0, [[0, 0], [0, 0], [5, 0], [10, 0]]), 0.5)
    assert samples.xy[-1] == pytest.approx([10.0, 0.0])


def test_invalid_grids_are_rejected():
    g, road, links = _junction()
    with pytest.raises(GeometryMismatchError):
        build_road_prior(road[:-1], g, links)
    with pytest.raises(EmptyRoadMaskError):
        build_road_prior(np.zeros_like(road), g, links)
    with pytest.raises(EmptyRoadMaskError):
        road_mask_from_occupancy(np.full((4, 4), OCC_OCCUPIED, dtype=np.int8))
    far = [RoadLink('far', 5.0, [[500.0, 500.0], [600.0, 500.0]])]
    with pytest.raises(RoadPriorError, match='no road link passes through the map'):
        build_road_prior(road, g, far)


def test_files_round_trip_and_validation(tmp_path):
    g, road, links = _junction()
    occupancy = np.where(road, OCC_FREE, OCC_OCCUPIED).astype(np.int8)
    save_map_server(tmp_path / 'road_map.yaml', occupancy, g)
    save_road_links(tmp_path / 'road_links.yaml', links)
    prior = load_road_prior(tmp_path / 'road_map.yaml', tmp_path / 'road_links.yaml', geometry=g)
    np.testing.assert_array_equal(prior.road, road)
    assert [link.link_id for link in prior.links] == ['main', 'side']
    # A map that does not match the activity geometry is refused with a clear error.
    other = GridGeometry(0.5, 160, 100, -10.5, -20.0)
    with pytest.raises(GeometryMismatchError, match='origin'):
        load_road_prior(tmp_path / 'road_map.yaml', tmp_path / 'road_links.yaml', geometry=other)
    bad = tmp_path / 'bad_links.yaml'
    for content, message in [
        ({'frame_id': 'odom', 'links': [{'id': 'a', 'width': 5.0, 'points': [[0, 0], [1, 0]]}]}, 'frame'),
        ({'links': [{'id': 'a', 'width': 5.0, 'points': [[0, 0], [1, 0]]},
                    {'id': 'a', 'width': 5.0, 'points': [[0, 0], [1, 0]]}]}, 'duplicate'),
        ({'links': [{'id': 'a', 'width': 5.0, 'points': [[0, 0]]}]}, 'two distinct'),
        ({'links': [{'id': 'a', 'points': [[0, 0], [1, 0]]}]}, 'width'),
        ({'links': []}, 'no road links'),
    ]:
        bad.write_text(yaml.safe_dump(content))
        with pytest.raises(RoadPriorError, match=message):
            load_road_links(bad)
    with pytest.raises(RoadPriorError):
        load_road_links(tmp_path / 'missing.yaml')


def test_zhang_suen_thins_a_bar_to_one_cell():
    bar = np.zeros((11, 30), dtype=bool)
    bar[3:8, 2:28] = True
    skeleton = zhang_suen_thinning(bar)
    assert skeleton.any()
    assert np.all(skeleton.sum(axis=0)[6:24] == 1)
    assert np.all(np.nonzero(skeleton[:, 6:24])[0] == 5)


def test_centreline_links_from_a_junction_mask():
    g, road, _ = _junction()
    links = centreline_links_from_mask(road, g, min_branch_length=5.0)
    directions = []
    for link in links:
        d = link.points[-1] - link.points[0]
        directions.append(abs(math.atan2(d[1], d[0])))
        assert link.width == pytest.approx(7.0 if directions[-1] < 0.3 else 6.0, abs=0.6)
    assert any(d < 0.2 for d in directions) and any(abs(d - math.pi / 2) < 0.2 for d in directions)
    prior = build_road_prior(road, g, links)
    r, c = g.world_to_cell(50.0, 6.0)
    assert prior.link_direction[int(r), int(c)] % math.pi == pytest.approx(0.0, abs=0.1) or \
        prior.link_direction[int(r), int(c)] % math.pi == pytest.approx(math.pi, abs=0.1)
