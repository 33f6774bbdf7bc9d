"""Road priors from OpenStreetMap: the shipped extract test/data/small_town.osm, built and checked."""
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from pedsem_ros.priors.local_frame import LocalFrame, LocalFrameError
from pedsem_ros.priors.network import PriorBuildError, write_prior
from pedsem_ros.priors.osm import osm_centrelines, parse_width, prior_from_osm, read_osm_ways, way_width
from pedsem_ros.semantics.road_prior import load_road_prior

OSM = Path(__file__).parent / 'data' / 'small_town.osm'
LAT0, LON0 = 47.3769, 8.5417
RES = 0.5
#: way id -> (expected width m, expected number of links): Main Street (primary, lanes=2, split at
#: two junctions), Elm Street (residential, no tags, split at Main), Oak Lane (width=5.5), a
#: one-way service road; the footway (sharing a node with Main), cycleway and building are no road.
EXPECTED = {100: (2 * 3.25, 3), 101: (2 * 3.0, 2), 102: (5.5, 1), 103: (3.0, 1)}


def _nodes():
    root = ET.parse(OSM).getroot()
    return {int(n.get('id')): (float(n.get('lat')), float(n.get('lon'))) for n in root.iter('node')}


def _haversine(a, b, radius=6371008.8):
    (lat1, lon1), (lat2, lon2) = np.radians(a), np.radians(b)
    h = math.sin((lat2 - lat1) / 2) ** 2 + math.cos(lat1) * math.cos(lat2) * math.sin((lon2 - lon1) / 2) ** 2
    return 2 * radius * math.asin(math.sqrt(h))


@pytest.fixture(scope='module')
def built():
    return prior_from_osm(OSM, LocalFrame(LAT0, LON0), RES, margin=10.0)


def test_only_road_ways_are_read():
    ways = read_osm_ways(OSM)
    assert sorted(way.way_id for way in ways) == sorted(EXPECTED)


def test_links_split_at_junctions_with_widths_from_tags_lanes_and_defaults():
    centrelines, junctions = osm_centrelines(read_osm_ways(OSM), LocalFrame(LAT0, LON0))
    # Node 4 is shared with the footway only: not a junction.
    assert junctions == {3, 5, 13}
    for way_id, (width, count) in EXPECTED.items():
        mine = [c for c in centrelines if c.link_id.split('_')[0] == f'way{way_id}']
        assert len(mine) == count
        assert all(c.width == pytest.approx(width) for c in mine)
    assert len(centrelines) == 7
    # Every link ends at a junction or a dead end; the three pieces of Main Street meet end to end.
    main = sorted((c for c in centrelines if c.link_id.startswith('way100')), key=lambda c: c.points[0, 0])
    for first, second in zip(main[:-1], main[1:]):
        assert np.allclose(first.points[-1], second.points[0])


def test_projection_distances_agree_with_haversine():
    nodes = _nodes()
    frame = LocalFrame(LAT0, LON0)
    ids = sorted(nodes)
    lat = np.array([nodes[i][0] for i in ids])
    lon = np.array([nodes[i][1] for i in ids])
    xy = frame.to_map(lon, lat)
    assert np.allclose(xy[ids.index(4)], 0.0, atol=1e-6)   # node 4 is the origin
    errors = []
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            truth = _haversine(nodes[ids[a]], nodes[ids[b]])
            errors.append(abs(np.hypot(*(xy[a] - xy[b])) - truth) / truth)
    assert max(errors) < 0.005
    # x is east, y north: node 7 lies 150 m east, node 13 about 100 m north of the origin.
    assert xy[ids.index(7)][0] == pytest.approx(_haversine(nodes[4], nodes[7]), rel=0.005)
    assert abs(xy[ids.index(7)][1]) < 0.5
    assert xy[ids.index(13)][1] > 99.0


def test_heading_rotates_the_map():
    nodes = _nodes()
    lat, lon = np.array([nodes[7][0], nodes[13][0]]), np.array([nodes[7][1], nodes[13][1]])
    east = LocalFrame(LAT0, LON0).to_map(lon, lat)
    north_up = LocalFrame(LAT0, LON0, heading_deg=90.0).to_map(lon, lat)
    # With x pointing north, (east, north) becomes (north, -east): the east node is at -y.
    assert np.allclose(north_up, np.column_stack([east[:, 1], -east[:, 0]]), atol=1e-6)
    assert north_up[0, 1] < -149.0
    with pytest.raises(LocalFrameError, match='latitude'):
        LocalFrame(95.0, 0.0)


def _across(road, geometry, x=None, y=None):
    """Road width (m) measured along one grid column (at x) or one grid row (at y)."""
    if x is not None:
        _, col = geometry.world_to_cell(x, 0.0)
        return np.count_nonzero(road[:, int(col)]) * geometry.resolution
    row, _ = geometry.world_to_cell(0.0, y)
    return np.count_nonzero(road[int(row), :]) * geometry.resolution


def test_road_surface_widths_on_the_grid(built):
    g, road = built.geometry, built.road
    assert _across(road, g, x=-125.0) == pytest.approx(6.5, abs=RES)    # Main Street only there
    assert _across(road, g, y=-75.0) == pytest.approx(6.0, abs=RES)     # Elm Street only there
    # The footway and the cycleway are not road.
    for x, y in [(0.0, -30.0), (0.0, 30.0), (-120.0, -25.0), (120.0, -25.0)]:
        row, col = g.world_to_cell(x, y)
        assert not road[int(row), int(col)]
    # The grid covers the roads plus the margin.
    x0, y0, x1, y1 = g.extent
    assert x0 < -150.4 - 3.25 - 9.5 and x1 > 150.4 + 3.25 + 9.5 and y1 > 110.0 + 1.5 + 9.5


def test_prior_round_trips_through_load_road_prior(built, tmp_path):
    write_prior(tmp_path, built.road, built.geometry, built.links)
    prior = load_road_prior(tmp_path / 'road_map.yaml', tmp_path / 'road_links.yaml')
    assert prior.geometry.same_as(built.geometry)
    assert np.array_equal(prior.road, built.road)
    assert [link.link_id for link in prior.links] == [link.link_id for link in built.links]
    for mine, theirs in zip(built.links, prior.links):
        assert theirs.width == mine.width and np.allclose(theirs.points, mine.points, atol=1e-4)
    # The local width measured on the road agrees with the tags: exact to a cell on Main Street
    # (axis-aligned), to a cell diagonal on Oak Lane (diagonal: the nearest non-road cell's corner).
    for link_id, width, tolerance in [('way100_0', 6.5, RES), ('way102', 5.5, RES * math.sqrt(2))]:
        index = next(i for i, link in enumerate(prior.links) if link.link_id == link_id)
        samples = prior.samples[index].xy
        middle = samples[len(samples) // 3: 2 * len(samples) // 3]
        rows, cols = prior.geometry.world_to_cell(middle[:, 0], middle[:, 1])
        assert np.median(prior.road_width[rows, cols]) == pytest.approx(width, abs=tolerance)


def test_pbf_gives_the_same_prior(built, tmp_path):
    osmium = pytest.importorskip('osmium')
    pbf = tmp_path / 'small_town.osm.pbf'
    writer = osmium.SimpleWriter(str(pbf))
    try:
        for obj in osmium.FileProcessor(str(OSM)):
            if obj.is_node():
                writer.add_node(obj)
            elif obj.is_way():
                writer.add_way(obj)
    finally:
        writer.close()
    again = prior_from_osm(pbf, LocalFrame(LAT0, LON0), RES, margin=10.0)
    assert np.array_equal(again.road, built.road)
    assert all(np.allclose(a.points, b.points) for a, b in zip(again.links, built.links))


def test_width_tags_and_defaults():
    assert parse_width('7') == 7.0 and parse_width('7.5 m') == 7.5 and parse_width('6,5') == 6.5
    assert parse_width('20 ft') == pytest.approx(6.096) and parse_width("6'6\"") == pytest.approx(1.9812)
    assert parse_width('wide') is None and parse_width('0') is None and parse_width(None) is None
    assert way_width({'highway': 'residential', 'width': 'narrow', 'lanes': '1'})[0] == 3.0
    assert way_width({'highway': 'primary', 'lanes': '2;3'})[0] == pytest.approx(3 * 3.25)
    assert way_width({'highway': 'residential', 'oneway': 'yes'})[0] == 3.0
    assert way_width({'highway': 'motorway', 'oneway': 'yes'})[0] == pytest.approx(7.2)


def test_bad_inputs_are_one_line_errors(tmp_path):
    frame = LocalFrame(LAT0, LON0)
    with pytest.raises(PriorBuildError, match='no such file'):
        prior_from_osm(tmp_path / 'missing.osm', frame, RES)
    broken = tmp_path / 'broken.osm'
    broken.write_text('<osm><node id="1" lat="1" lon="1"></osm>')
    with pytest.raises(PriorBuildError, match='cannot read') as info:
        prior_from_osm(broken, frame, RES)
    assert '\n' not in str(info.value)
    footways = tmp_path / 'footways.osm'
    footways.write_text('<osm version="0.6"><node id="1" lat="47.3769" lon="8.5417"/>'
                        '<node id="2" lat="47.3770" lon="8.5417"/><way id="9"><nd ref="1"/><nd ref="2"/>'
                        '<tag k="highway" v="footway"/></way></osm>')
    with pytest.raises(PriorBuildError, match='footways'):
        prior_from_osm(footways, frame, RES)
    with pytest.raises(PriorBuildError, match='cells'):
        prior_from_osm(OSM, frame, 0.01, margin=1000.0)


def _walk(points, speed, dt=0.4):
    arc = np.r_[0.0, np.cumsum(np.hypot(*np.diff(points, axis=0).T))]
    stations = np.arange(0.0, arc[-1], speed * dt)
    return np.column_stack([np.interp(stations, arc, points[:, 0]), np.interp(stations, arc, points[:, 1])])


def test_semantic_mapping_on_the_osm_prior(built):
    """Sidewalks along both kerbs of Main Street and a crossing at x = -100 m, mapped on the prior."""
    from pedsem_ros.evaluation.semantic_metrics import match_points
    from pedsem_ros.semantics.road_prior import build_road_prior
    from pedsem_ros.semantics.semantic_map import SemanticMapper
    from pedsem_ros.semantics.synthetic import axial_activity_layers

    rng = np.random.default_rng(0)
    half = 3.25                                   # Main Street: 2 lanes x 3.25 m
    south, north = (-half - 2.5, -half), (half, half + 2.5)
    x_cross = -100.0
    tracks = []
    for _ in range(300):
        kind = rng.choice(3, p=[0.4, 0.35, 0.25])
        lane_s, lane_n = rng.uniform(south[0] + 0.4, south[1] - 0.4), rng.uniform(north[0] + 0.4, north[1] - 0.4)
        if kind < 2:
            lane = lane_s if kind == 0 else lane_n
            points = np.array([[-145.0, lane], [-60.0, lane]])
        else:
            x = x_cross + rng.uniform(-1.0, 1.0)
            start, end = (rng.uniform(-145.0, x_cross - 3.0) if rng.random() < 0.5 else rng.uniform(x_cross + 3.0, -60.0)
                          for _ in range(2))
            points = np.array([[start, lane_s], [x, lane_s], [x, lane_n], [end, lane_n]])
        if rng.random() < 0.5:
            points = points[::-1]
        xy = _walk(points, rng.uniform(1.0, 1.6))
        tracks.append(xy + rng.normal(0.0, 0.08, xy.shape))
    prior = build_road_prior(built.road, built.geometry, built.links)
    result = SemanticMapper().run(axial_activity_layers(tracks, built.geometry), prior)

    x, y = built.geometry.cell_centres()
    walked = (x > -145.0) & (x < -60.0)
    truth_sidewalk = walked & ~built.road & (((y >= south[0]) & (y < south[1])) | ((y > north[0]) & (y <= north[1])))
    sidewalk = result.grid['sidewalk'] > 0.5
    assert np.count_nonzero(sidewalk & truth_sidewalk) / np.count_nonzero(sidewalk) > 0.95
    assert np.count_nonzero(sidewalk & truth_sidewalk) / np.count_nonzero(truth_sidewalk) > 0.6
    truth_crossing = built.road & (np.abs(x - x_cross) <= 1.5) & (np.abs(y) <= half)
    crossing = result.grid['crossing'] > 0.5
    assert np.count_nonzero(crossing & truth_crossing) / np.count_nonzero(crossing) > 0.9
    assert np.count_nonzero(crossing & truth_crossing) / np.count_nonzero(truth_crossing) > 0.4
    match = match_points(np.array([o.position for o in result.ee_objects]),
                         np.array([[x_cross, -half], [x_cross, half]]), 3.0)
    assert match.recall == 1.0 and match.precision == 1.0


def test_a_node_missing_from_the_extract_ends_the_way_there(tmp_path):
    partial = tmp_path / 'partial.osm'
    partial.write_text('<osm version="0.6">'
                       + ''.join(f'<node id="{i}" lat="{47.3769 + 1e-4 * i}" lon="8.5417"/>' for i in (1, 2, 4, 5))
                       + '<way id="9">' + ''.join(f'<nd ref="{i}"/>' for i in range(1, 6))
                       + '<tag k="highway" v="residential"/></way></osm>')
    centrelines, _ = osm_centrelines(read_osm_ways(partial), LocalFrame(LAT0, LON0))
    assert [c.link_id for c in centrelines] == ['way9_0', 'way9_1']
    assert [len(c.points) for c in centrelines] == [2, 2]
    assert centrelines[1].points[0, 1] - centrelines[0].points[-1, 1] == pytest.approx(22.24, abs=0.05)


def test_a_roundabout_way_is_split_at_its_arms(tmp_path):
    """A closed junction=roundabout way of 12 nodes (radius 15 m) with four arms on every third node."""
    metres_lat = 111_195.0
    metres_lon = metres_lat * math.cos(math.radians(LAT0))

    def node(node_id, east, north):
        return f'<node id="{node_id}" lat="{LAT0 + north / metres_lat:.8f}" lon="{LON0 + east / metres_lon:.8f}"/>'

    ring = [(i + 1, 15.0 * math.cos(2 * math.pi * i / 12), 15.0 * math.sin(2 * math.pi * i / 12)) for i in range(12)]
    arms = [(100 + i, 60.0 * math.cos(2 * math.pi * 3 * i / 12), 60.0 * math.sin(2 * math.pi * 3 * i / 12))
            for i in range(4)]
    text = '<osm version="0.6">' + ''.join(node(*n) for n in ring + arms)
    text += ('<way id="1">' + ''.join(f'<nd ref="{i}"/>' for i in list(range(1, 13)) + [1])
             + '<tag k="highway" v="primary"/><tag k="junction" v="roundabout"/><tag k="oneway" v="yes"/></way>')
    for i in range(4):
        text += (f'<way id="{10 + i}"><nd ref="{1 + 3 * i}"/><nd ref="{100 + i}"/>'
                 '<tag k="highway" v="residential"/></way>')
    path = tmp_path / 'roundabout.osm'
    path.write_text(text + '</osm>')
    centrelines, junctions = osm_centrelines(read_osm_ways(path), LocalFrame(LAT0, LON0))
    assert junctions == {1, 4, 7, 10}
    quarters = [c for c in centrelines if c.link_id.startswith('way1_')]
    assert len(quarters) == 4 and len(centrelines) == 8
    for quarter in quarters:            # each quarter ring: 4 nodes, 15 m from the centre
        assert len(quarter.points) == 4
        assert np.allclose(np.hypot(*quarter.points.T), 15.0, rtol=0.005)
    assert all(c.width == pytest.approx(3.25) for c in quarters)   # oneway primary: one lane
