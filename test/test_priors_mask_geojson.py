"""Road priors from a map_server map, a labelled image and GeoJSON (metric and lon/lat)."""
import json
import math

import cv2
import numpy as np
import pytest

from pedsem_ros.core.grid import OCC_FREE, OCC_OCCUPIED, GridGeometry, save_map_server
from pedsem_ros.priors.geojson import prior_from_geojson
from pedsem_ros.priors.local_frame import LocalFrame
from pedsem_ros.priors.mask_source import prior_from_map_or_image
from pedsem_ros.priors.network import PriorBuildError, write_prior
from pedsem_ros.semantics.road_prior import load_road_prior, sample_link

RES = 0.5


def _cross_road(g):
    """A 7 m east-west road at y = 20 m and a 6 m diagonal road through (40, 20) at 45 degrees."""
    x, y = g.cell_centres()
    return (np.abs(y - 20.0) <= 3.5) | (np.abs((x - 40.0) - (y - 20.0)) / math.sqrt(2) <= 3.0)


def test_map_server_mask_round_trip(tmp_path):
    g = GridGeometry(RES, 160, 80, -10.0, -10.0)
    road = _cross_road(g)
    save_map_server(tmp_path / 'in.yaml', np.where(road, OCC_FREE, OCC_OCCUPIED), g)
    built = prior_from_map_or_image(tmp_path / 'in.yaml')
    assert built.geometry.same_as(g) and np.array_equal(built.road, road)
    # Two roads crossing at 45 degrees thin into two 3-way junctions 8.5 m apart (further than
    # the road is wide), so: two links per road and the short one between the junctions.
    assert len(built.links) == 5
    chords = [link.points[-1] - link.points[0] for link in built.links]
    diagonal = [link for link, d in zip(built.links, chords) if abs(d[1]) > 0.5 * abs(d[0])]
    assert len(diagonal) == 2
    # The long diagonal arm runs at 45 degrees (the short one, cut by the grid's top edge 10 m from
    # the crossing, is mostly the crossing's own medial axis).
    longest = max(diagonal, key=lambda link: np.hypot(*(link.points[-1] - link.points[0])))
    tangent = sample_link(longest, RES).tangent
    middle = tangent[len(tangent) // 4: 3 * len(tangent) // 4]
    angle = np.degrees(np.arctan2(middle[:, 1], middle[:, 0])) % 180.0
    assert np.percentile(np.abs(angle - 45.0), 90) < 3.0
    write_prior(tmp_path / 'out', built.road, built.geometry, built.links)
    prior = load_road_prior(tmp_path / 'out' / 'road_map.yaml', tmp_path / 'out' / 'road_links.yaml')
    assert np.array_equal(prior.road, road) and len(prior.links) == 5


def test_labelled_image(tmp_path):
    g = GridGeometry(RES, 160, 80, 5.0, -3.0)
    road = _cross_road(GridGeometry(RES, 160, 80, -10.0, -10.0))
    labels = np.where(road, 7, 2).astype(np.uint8)
    labels[:5, :5] = 9                      # another label, not road
    image = labels[::-1]                    # image top row = highest y
    cv2.imwrite(str(tmp_path / 'labels.png'), image)
    built = prior_from_map_or_image(tmp_path / 'labels.png', [7], RES, (5.0, -3.0))
    assert built.geometry.same_as(g)
    assert np.array_equal(built.road, road)
    both = prior_from_map_or_image(tmp_path / 'labels.png', [7, 9], RES, (5.0, -3.0))
    assert np.count_nonzero(both.road) == np.count_nonzero(road) + 25
    with pytest.raises(PriorBuildError, match='needs --resolution'):
        prior_from_map_or_image(tmp_path / 'labels.png', [7])
    with pytest.raises(PriorBuildError, match=r'values present: \[2, 7, 9\]'):
        prior_from_map_or_image(tmp_path / 'labels.png', [1], RES)
    with pytest.raises(PriorBuildError, match='needs --road-value'):
        prior_from_map_or_image(tmp_path / 'labels.png', [], RES)
    (tmp_path / 'junk.png').write_bytes(b'not a png')
    with pytest.raises(PriorBuildError, match='not an image'):
        prior_from_map_or_image(tmp_path / 'junk.png', [7], RES)


def _collection(*features):
    return {'type': 'FeatureCollection', 'features': list(features)}


def _feature(kind, coordinates, **properties):
    return {'type': 'Feature', 'geometry': {'type': kind, 'coordinates': coordinates}, 'properties': properties}


def test_geojson_centre_lines_in_metres(tmp_path):
    path = tmp_path / 'roads.geojson'
    path.write_text(json.dumps(_collection(
        _feature('LineString', [[0, 0], [80, 0]], width=7.0, id='main'),
        _feature('LineString', [[40, 0], [40, 50]], highway='residential'),
        _feature('Point', [10, 10]))))
    built = prior_from_geojson(path, RES, margin=5.0)
    assert [link.link_id for link in built.links] == ['main', '1']
    assert [link.width for link in built.links] == [7.0, 6.0]
    assert 'other features ignored' in built.summary
    g = built.geometry
    _, col = g.world_to_cell(20.0, 0.0)
    assert np.count_nonzero(built.road[:, int(col)]) * RES == pytest.approx(7.0, abs=RES)
    assert g.extent[0] <= -3.5 - 5.0 + 1e-9 and g.extent[3] >= 50.0 + 3.0 + 5.0 - 1e-9
    with pytest.raises(PriorBuildError, match='needs a "width"'):
        path.write_text(json.dumps(_feature('LineString', [[0, 0], [10, 0]])))
        prior_from_geojson(path, RES)


def test_geojson_polygons_in_lon_lat(tmp_path):
    """A 10 m x 200 m road rectangle given in lon/lat: its centre line is one 10 m link."""
    frame = LocalFrame(51.5, -0.12)
    metres_per_deg_lat = 111_250.0          # near 51.5 N; the test checks against the projection itself
    metres_per_deg_lon = metres_per_deg_lat * math.cos(math.radians(51.5))
    corners = [(-100, -5), (100, -5), (100, 5), (-100, 5), (-100, -5)]
    ring = [[-0.12 + e / metres_per_deg_lon, 51.5 + n / metres_per_deg_lat] for e, n in corners]
    path = tmp_path / 'surface.geojson'
    path.write_text(json.dumps(_collection(_feature('Polygon', [ring]))))
    built = prior_from_geojson(path, RES, frame=frame, margin=5.0)
    xy = frame.to_map(np.array(ring)[:, 0], np.array(ring)[:, 1])
    area = 0.5 * abs(np.dot(xy[:-1, 0], xy[1:, 1]) - np.dot(xy[1:, 0], xy[:-1, 1]))
    assert np.count_nonzero(built.road) * RES ** 2 == pytest.approx(area, rel=0.02)
    (link,) = built.links
    width = np.ptp(xy[:, 1])
    assert link.width == pytest.approx(width, abs=RES)
    assert np.ptp(link.points[:, 1]) < RES and np.ptp(link.points[:, 0]) > np.ptp(xy[:, 0]) - 2 * width


def test_geojson_errors_are_one_line(tmp_path):
    path = tmp_path / 'bad.geojson'
    for content, message in [('{', 'not valid JSON'), ('[]', 'not a GeoJSON'),
                             (json.dumps(_collection(_feature('Point', [0, 0]))), 'no road polygon'),
                             (json.dumps(_feature('LineString', [[0, 0], ['a', 1]], width=3)), 'coordinates')]:
        path.write_text(content)
        with pytest.raises(PriorBuildError, match=message) as info:
            prior_from_geojson(path, RES)
        assert '\n' not in str(info.value)
    with pytest.raises(PriorBuildError, match='cannot read'):
        prior_from_geojson(tmp_path / 'missing.geojson', RES)


def test_geojson_polygon_holes_and_the_cli(tmp_path):
    from pedsem_ros.cli.main import main
    from pedsem_ros.semantics.prior_check import check_prior, prior_files
    square = [[0, 0], [40, 0], [40, 40], [0, 40], [0, 0]]
    hole = [[15, 15], [25, 15], [25, 25], [15, 25], [15, 15]]
    strip = [[60, 0], [70, 0], [70, 40], [60, 40], [60, 0]]
    path = tmp_path / 'plaza.geojson'
    path.write_text(json.dumps(_feature('MultiPolygon', [[square, hole], [strip]])))
    built = prior_from_geojson(path, RES, margin=5.0)
    assert np.count_nonzero(built.road) * RES ** 2 == pytest.approx(1600 - 100 + 400, rel=0.01)
    x, y = built.geometry.cell_centres()
    assert not built.road[(np.abs(x - 20) < 4) & (np.abs(y - 20) < 4)].any()
    assert main(['prior', 'from-geojson', str(path), '--resolution', str(RES), '--margin', '5',
                 '--out', str(tmp_path / 'prior')]) == 0
    assert check_prior(*prior_files(tmp_path / 'prior')).usable
