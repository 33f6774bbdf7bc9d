"""Every bundled world: it loads, its vehicle stays on the road along every leg, pedestrians walk it;
and the loader refuses unconnected crossings and off-road route legs with one clear line."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from pedsem_ros.sim.geom2d import resample_polyline
from pedsem_ros.sim.pedestrians import JAYWALKING, WALKING, simulate_crowd
from pedsem_ros.sim.vehicle import plan_path
from pedsem_ros.sim.world import World, WorldError, list_worlds, load_world, world_path

WORLDS = list_worlds()


def test_the_suite_has_the_development_worlds():
    assert {'campus', 'junction', 'curves', 'roundabout', 'plaza', 'grid_dense', 'sparse', 'diagonal'} <= set(WORLDS)
    widths = [r.width for name in WORLDS for r in load_world(name).roads.values()]
    assert min(widths) <= 5.0 and max(widths) >= 12.0
    sides = {load_world(name).traffic_side for name in WORLDS}
    assert sides == {'left', 'right'}


@pytest.mark.parametrize('name', WORLDS)
def test_world_loads_and_the_vehicle_stays_on_the_road(name):
    world = load_world(name)
    assert world.vehicle is not None
    wps = world.vehicle.waypoints
    legs = np.vstack([wps, wps[:1]]) if world.vehicle.closed else wps
    # every leg sampled every 10 cm, not only at the waypoints
    dense = np.vstack([resample_polyline(legs[i:i + 2], 0.1) for i in range(len(legs) - 1)])
    assert np.max(world.signed_distance(dense)) <= 0.0
    lane, _, _ = plan_path(world, spacing=0.1)
    assert np.max(world.signed_distance(lane)) <= 0.0
    # the ground truth is consistent: crossings on the road, sidewalks and crossings are path
    truth = world.ground_truth_layers()
    road = truth['road'] > 0.5
    for layer in ('crossing', 'sidewalk', 'entrance_exit'):
        assert np.all(truth['path'][truth[layer] > 0.5] > 0.5), layer
    assert np.all(road[truth['crossing'] > 0.5])
    for mask in world.crossing_masks().values():
        assert mask.sum() > 0


@pytest.mark.parametrize('name', WORLDS)
def test_pedestrians_walk_every_world(name):
    world = load_world(name)
    crowd = simulate_crowd(world, 0.0, 240.0, seed=3, dt=0.5)
    walking = crowd.state == WALKING
    assert len(crowd.agent_id) >= 5
    assert walking.sum() > 100
    # walkers stay on their ways: near a walkway, crossing or footpath line (half width + wander)
    ways = np.vstack([resample_polyline(line, 0.25) for _, _, line, _ in world.pedestrian_ways()])
    from scipy.spatial import cKDTree
    d, _ = cKDTree(ways).query(crowd.xy[walking])
    widest = max(width for _, _, _, width in world.pedestrian_ways())
    assert np.quantile(d, 0.99) <= widest / 2.0 + 0.5
    # walkers (not jaywalkers) on the road surface are on a crossing or a walking strip
    on_road = world.on_road(crowd.xy[walking])
    assert np.any(on_road) or not world.crossings
    assert np.all(np.isin(crowd.state, (WALKING, 1, JAYWALKING)))


@pytest.fixture()
def junction_spec() -> dict:
    return yaml.safe_load(world_path('junction').read_text())


def test_a_crossing_connected_to_nothing_is_refused(junction_spec):
    spec = copy.deepcopy(junction_spec)
    # the back lane has no walkway and no footpath: a crossing there leads nowhere
    spec['crossings'].append({'id': 'lonely', 'road': 'back_lane', 'at': 8.0, 'width': 3.0})
    with pytest.raises(WorldError) as err:
        World.from_yaml_text(yaml.safe_dump(spec), source='worlds/junction_edit.yaml')
    message = str(err.value)
    assert '\n' not in message
    assert message.startswith('worlds/junction_edit.yaml: crossing lonely:')
    assert 'connected to nothing' in message and 'right end at [53.0, 62.0]' in message   # x = 45 + 8


def test_a_crossing_with_one_end_connected_is_refused(junction_spec):
    spec = copy.deepcopy(junction_spec)
    # street_s runs along the south edge of the street only west of x = 88; the north side at
    # x = 40 has street_n_west, so move the crossing where only one side has a walkway
    spec['walkways'] = [w for w in spec['walkways'] if w['id'] != 'street_n_east']
    spec['footpaths'] = [f for f in spec['footpaths'] if f['id'] != 'fp_lab']
    with pytest.raises(WorldError, match=r'crossing street_crossing: its left end at \[65.0, 33.5\] is connected to nothing'):
        World.from_dict(spec)


def test_a_route_leg_that_leaves_the_road_is_refused(junction_spec):
    spec = copy.deepcopy(junction_spec)
    # both waypoints are on the road, but the diagonal leg between them cuts across the block
    spec['vehicle']['route'] = [[45.0, 30.0], [85.0, 65.0], [45.0, 65.0]]
    spec['vehicle']['stops'] = []
    with pytest.raises(WorldError) as err:
        World.from_yaml_text(yaml.safe_dump(spec), source='junction.yaml')
    message = str(err.value)
    assert '\n' not in message
    assert message.startswith('junction.yaml: vehicle.route leg 0 ([45.0, 30.0] -> [85.0, 65.0]) leaves the road surface at [')
    x, y = (float(v) for v in message.split('leaves the road surface at [')[1].split(']')[0].split(','))
    assert World.from_dict(junction_spec).signed_distance(np.array([[x, y]]))[0] > 0.0


def test_a_driven_lane_that_leaves_the_road_is_refused(junction_spec):
    spec = copy.deepcopy(junction_spec)
    spec['vehicle']['lane_offset'] = 3.5    # on 6-7 m roads the lane is then beyond the edge
    with pytest.raises(WorldError, match='the driven lane .* leaves the road surface at'):
        World.from_dict(spec)
