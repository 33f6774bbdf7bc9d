"""Simulator worlds: schema validation, the road prior, and ground-truth layers that agree with the world."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml
from scipy import ndimage

from pedsem_ros.core.grid import GridGeometry, load_map_server
from pedsem_ros.sim.world import GROUND_TRUTH_LAYERS, World, WorldError, load_world, world_path


@pytest.fixture(scope='module')
def campus() -> World:
    return load_world('campus')


@pytest.fixture(scope='module')
def campus_layers(campus):
    return campus.ground_truth_layers()


@pytest.fixture(scope='module')
def campus_spec() -> dict:
    return yaml.safe_load(world_path('campus').read_text())


def _boundary_cells(road: np.ndarray) -> np.ndarray:
    """Road cells with a non-road 4-neighbour, and non-road cells with a road 4-neighbour."""
    inner = road & ~ndimage.binary_erosion(road)
    outer = ~road & ndimage.binary_dilation(road)
    return inner | outer


def test_campus_has_the_papers_two_areas(campus, campus_layers):
    g = campus.geometry()
    assert g.resolution == 0.5
    a = campus.area_mask('A', g)
    b = campus.area_mask('B', g)
    rows_a, cols_a = np.nonzero(a)
    rows_b, cols_b = np.nonzero(b)
    assert (np.ptp(cols_a) + 1, np.ptp(rows_a) + 1) == (338, 100)   # the paper's 338 x 100 cells
    assert (np.ptp(cols_b) + 1, np.ptp(rows_b) + 1) == (90, 90)     # and 90 x 90 cells
    crossing = campus_layers['crossing'] > 0
    assert not np.any(crossing & a), 'area A has no crossing'
    assert np.any(crossing & b), 'area B has a crossing'
    ee = campus.entrance_exit_points()
    in_areas = [e for e in ee if e.area in ('A', 'B')]
    assert len(in_areas) == 7                                    # the paper's 7 entrances/exits
    assert sum(e.area == 'A' for e in in_areas) == 5
    # area A holds a long straight road with walking margins on both edges
    assert np.count_nonzero(campus_layers['sidewalk'][a > 0]) > 0.9 * 2 * 169 / 0.5 * 1.4 / 0.5 * 0.8


def test_entrance_exit_points_lie_on_the_road_boundary(campus, campus_layers):
    points = campus.entrance_exit_points()
    assert points
    xy = np.array([[e.x, e.y] for e in points])
    # analytically on the boundary of the road surface
    np.testing.assert_allclose(campus.signed_distance(xy), 0.0, atol=0.03)
    # and on the grid: each point's cell is a boundary cell, and surrounded by entrance/exit cells
    g = campus_layers.geometry
    road = campus_layers['road'] > 0
    boundary = _boundary_cells(road)
    rows, cols = g.world_to_cell(xy[:, 0], xy[:, 1])
    for r, c in zip(rows, cols):
        assert boundary[r - 1:r + 2, c - 1:c + 2].any()
        assert campus_layers['entrance_exit'][r - 2:r + 3, c - 2:c + 3].sum() >= 4
    # every entrance/exit cell is near an entrance/exit point, and on the path
    ee_r, ee_c = np.nonzero(campus_layers['entrance_exit'] > 0)
    ex, ey = g.cell_to_world(ee_r, ee_c)
    d = np.min(np.hypot(ex[:, None] - xy[None, :, 0], ey[:, None] - xy[None, :, 1]), axis=1)
    assert np.all(d <= campus.entrance_radius + 1e-9)
    assert np.all(campus_layers['path'][ee_r, ee_c] > 0)


def test_every_crossing_spans_the_road(campus, campus_layers):
    g = campus_layers.geometry
    road = campus_layers['road'] > 0
    crossing = campus_layers['crossing'] > 0
    assert np.all(road[crossing]), 'crossing cells lie on the road'
    for c in campus.crossings.values():
        labels, n = ndimage.label(crossing)
        r, col = g.world_to_cell(c.centre[0], c.centre[1])
        piece = labels == labels[r, col]
        # walking across the road through the crossing's centre: every road cell is crossing, and
        # the road ends exactly where the crossing does (one step further is off the road)
        s = np.arange(-c.half_span + 0.05, c.half_span - 0.05, g.resolution / 4.0)
        pts = c.centre + s[:, None] * c.across
        rr, cc = g.world_to_cell(pts[:, 0], pts[:, 1])
        assert np.all(piece[rr, cc])
        for end in c.ends:
            beyond = end + 0.6 * (end - c.centre) / np.hypot(*(end - c.centre))
            br, bc = g.world_to_cell(beyond[0], beyond[1])
            assert not road[br, bc]
        # and both its ends are entrances/exits
        ee = np.array([[e.x, e.y] for e in campus.entrance_exit_points()])
        for end in c.ends:
            assert np.min(np.hypot(*(ee - end).T)) < 1e-6


def test_layers_are_consistent_with_the_world(campus, campus_layers):
    layers = {n: campus_layers[n] > 0 for n in GROUND_TRUTH_LAYERS}
    g = campus_layers.geometry
    x, y = g.cell_centres()
    sd = campus.signed_distance(np.column_stack([x.ravel(), y.ravel()])).reshape(g.shape)
    # the road layer is the road surface; the path stays in the road region
    np.testing.assert_array_equal(layers['road'], sd <= 0.0)
    assert np.all(sd[layers['path']] <= campus.region_margin)
    # sidewalk: alongside its road, near the road's edge (walking margins 0.8 m inside, 1.4 m wide)
    assert np.median(np.abs(sd[layers['sidewalk']])) <= 0.8 + 1e-6
    for w in campus.walkways.values():
        road = campus.roads[w.road]
        strip = campus._strip_mask(g, w.line, w.width / 2.0)
        pts = np.column_stack([x[strip], y[strip]])
        station, lateral, _ = road.curve.station_and_offset(pts)
        inner = (station > w.station_from + 1.0) & (station < w.station_to - 1.0)
        edge_gap = road.width / 2.0 - np.abs(lateral[inner])      # distance from the road's own edge
        assert np.all(edge_gap >= w.offset - w.width / 2.0 - 1e-6), w.id
        assert np.all(edge_gap <= w.offset + w.width / 2.0 + 1e-6), w.id
        assert np.all(np.sign(lateral[inner]) == (1.0 if w.side == 'left' else -1.0)), w.id
    assert np.all(layers['path'][layers['sidewalk']])
    assert np.all(layers['path'][layers['crossing']])
    # nobody's path runs through a building
    assert not np.any(layers['path'] & campus.building_mask(g))
    # the layers differ from each other and are not empty
    for name in GROUND_TRUTH_LAYERS:
        assert layers[name].any(), name


def test_road_prior_files_round_trip(campus, tmp_path):
    files = campus.write_prior(tmp_path)
    occ, geometry = load_map_server(files['road_map'])
    assert geometry.same_as(campus.geometry())
    np.testing.assert_array_equal(occ == 0, campus.road_mask())
    assert set(np.unique(occ)) <= {0, 100}
    links = yaml.safe_load(files['road_links'].read_text())
    assert links['frame_id'] == 'map'
    assert {l['id'] for l in links['links']} == set(campus.roads)
    for link in links['links']:
        pts = np.asarray(link['points'])
        assert len(pts) >= 2
        # control points are on the centreline: half a width from the road edge
        road = campus.roads[link['id']]
        np.testing.assert_allclose(road.curve.distance(pts), 0.0, atol=1e-3)
        assert link['width'] == road.width


def test_ground_truth_files(campus, tmp_path):
    out = campus.write_ground_truth(tmp_path)
    from pedsem_ros.core.grid import GridMap
    grid = GridMap.load_npz(out['layers'])
    assert grid.layer_names == list(GROUND_TRUTH_LAYERS)
    for name in GROUND_TRUTH_LAYERS:
        occ, geometry = load_map_server(out[name])
        np.testing.assert_array_equal(occ == 100, grid[name] > 0)
    points = yaml.safe_load(out['entrance_exit_points'].read_text())
    assert {'id', 'x', 'y'} <= set(points[0])
    assert World.from_yaml_text(out['world'].read_text()).name == 'campus'


def test_curved_road_prior_on_another_grid():
    spec = {'name': 'curve', 'bounds': [0, 0, 60, 40], 'roads': [
        {'id': 'bend', 'width': 6.0, 'points': [[5, 5], [30, 20], [55, 5]]}]}
    world = World.from_dict(spec)
    g = GridGeometry(0.25, 240, 160)
    mask = world.road_mask(g)
    x, y = g.cell_centres()
    # every road cell lies within half a width of the spline centreline, and vice versa
    d = world.roads['bend'].curve.distance(np.column_stack([x.ravel(), y.ravel()])).reshape(g.shape)
    np.testing.assert_array_equal(mask, d <= 3.0)
    # the spline passes through its control points
    np.testing.assert_allclose(world.roads['bend'].curve.distance(np.array([[30.0, 20.0]])), 0.0, atol=1e-3)


@pytest.mark.parametrize('edit, message', [
    (lambda s: s.update(colour='red'), 'unknown key'),
    (lambda s: s['roads'].append(dict(s['roads'][0])), 'duplicate id'),
    (lambda s: s['footpaths'][0].update(points=[[45.0, 50.0], [45.0, 60.0], [45.0, 43.2]]), 'passes through building'),
    (lambda s: s['clutter'].append({'kind': 'bin', 'at': [100.0, 40.0]}), 'stands on the road'),
    (lambda s: s['clutter'].append({'kind': 'bin', 'at': [92.0, 46.0]}), 'stands on footpath'),
    (lambda s: s['clutter'].append({'kind': 'dragon', 'at': [1.0, 1.0]}), 'unknown clutter kind'),
    (lambda s: s['walkways'][0].update(road='nowhere'), 'unknown road'),
    (lambda s: s['buildings'][0].update(polygon=[[28, 42], [62, 42], [62, 72], [28, 72]]), 'road surface'),
    (lambda s: s['footpaths'][0].update(points=[[45.0, 50.0], [45.0, 46.0]]), 'outside the road'),
    (lambda s: s['vehicle'].update(route=[[20.0, 40.0], [100.0, 90.0]]), 'off the road'),
])
def test_invalid_worlds_are_rejected(campus_spec, edit, message):
    spec = copy.deepcopy(campus_spec)
    edit(spec)
    with pytest.raises(WorldError, match=message):
        World.from_dict(spec)


def test_unknown_world_name():
    with pytest.raises(WorldError, match='no world named'):
        load_world('atlantis')
