"""A prior built from the shipped OSM extract maps a bag of completed tracks through ``pedsem replay``."""
from pathlib import Path

import numpy as np

from pedsem_ros.cli.main import main as pedsem
from pedsem_ros.core.grid import load_map_server
from pedsem_ros.core.tracks import Track
from pedsem_ros.sim.track_level import write_completed_tracks_bag

OSM = Path(__file__).parent / 'data' / 'small_town.osm'
HALF = 3.25                                         # Main Street: primary, lanes=2, 2 x 3.25 m
SOUTH, NORTH = (-HALF - 2.5, -HALF), (HALF, HALF + 2.5)
X_CROSS = -100.0


def _walkers(count: int, seed: int = 0) -> list[Track]:
    """Pedestrians along both kerbs of Main Street (x -145 .. -60 m) and across it at x = -100 m."""
    rng = np.random.default_rng(seed)
    tracks = []
    for index in range(count):
        kind = rng.choice(3, p=[0.4, 0.35, 0.25])
        lane_s, lane_n = rng.uniform(SOUTH[0] + 0.4, SOUTH[1] - 0.4), rng.uniform(NORTH[0] + 0.4, NORTH[1] - 0.4)
        if kind < 2:
            lane = lane_s if kind == 0 else lane_n
            points = np.array([[-145.0, lane], [-60.0, lane]])
        else:
            x = X_CROSS + rng.uniform(-1.0, 1.0)
            start, end = (rng.uniform(-145.0, X_CROSS - 3.0) if rng.random() < 0.5 else rng.uniform(X_CROSS + 3.0, -60.0)
                          for _ in range(2))
            points = np.array([[start, lane_s], [x, lane_s], [x, lane_n], [end, lane_n]])
        if rng.random() < 0.5:
            points = points[::-1]
        arc = np.r_[0.0, np.cumsum(np.hypot(*np.diff(points, axis=0).T))]
        stations = np.arange(0.0, arc[-1], rng.uniform(1.0, 1.6) * 0.4)
        xy = np.column_stack([np.interp(stations, arc, points[:, 0]), np.interp(stations, arc, points[:, 1])])
        xy += rng.normal(0.0, 0.08, xy.shape)
        tracks.append(Track.from_positions(index + 1, 100.0 + 5.0 * index + 0.4 * np.arange(len(xy)), xy))
    return tracks


def test_replay_maps_tracks_on_a_prior_from_osm(tmp_path):
    prior = tmp_path / 'prior'
    assert pedsem(['prior', 'from-osm', str(OSM), '--origin', '47.3769', '8.5417', '--resolution', '0.5',
                   '--margin', '10', '--out', str(prior)]) == 0
    bag = write_completed_tracks_bag(_walkers(150), tmp_path / 'bag')
    out = tmp_path / 'out'
    assert pedsem(['prior', 'check', str(prior), str(bag)]) == 0
    assert pedsem(['replay', str(bag), '--road-map', str(prior / 'road_map.yaml'), '--road-links',
                   str(prior / 'road_links.yaml'), '--out', str(out), '--quiet', '--domain-id', '64']) == 0
    occupancy, geometry = load_map_server(out / 'path.yaml')
    _, prior_geometry = load_map_server(prior / 'road_map.yaml')
    assert geometry.same_as(prior_geometry)
    x, y = geometry.cell_centres()
    walked = (x > -145.0) & (x < -60.0) & (((y >= SOUTH[0]) & (y < SOUTH[1])) | ((y > NORTH[0]) & (y <= NORTH[1]))
                                          | ((np.abs(x - X_CROSS) <= 1.5) & (np.abs(y) <= HALF)))
    path = occupancy == 100
    assert np.count_nonzero(path & walked) / np.count_nonzero(path) > 0.95
    assert np.count_nonzero(path & walked) / np.count_nonzero(walked) > 0.5
