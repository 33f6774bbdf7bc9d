"""activity_learner_node in-process: a track-level simulator bag in, activity layers out."""
import json
import math

import numpy as np
import pytest
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from pedsem_ros import topics
from pedsem_ros.activity.activity_model import ACTIVITY_LAYERS
from pedsem_ros.activity.circular import axial_angle_difference
from pedsem_ros.bag import BagReader
from pedsem_ros.conversions.encoding import decode_grid_layers, encode_completed_tracks
from pedsem_ros.core.grid import load_map_server
from pedsem_ros.core.tracks import Track, tracks_to_points
from pedsem_ros.nodes.activity_learner import ActivityLearnerNode, direction_arrow_cells, speed_occupancy
from pedsem_ros.nodes.qos import MAP_QOS, TRACKS_QOS
from pedsem_ros.sim.track_level import simulate_tracks, write_completed_tracks_bag
from pedsem_ros.sim.world import load_world
from pedsem_ros.testing import Collector

FAST_GP = {'gp_max_hyper_points': 800, 'gp_hyper_block_size': 400}


def make_node(ros, **params):
    from rclpy.parameter import Parameter
    node = ActivityLearnerNode(context=ros.context,
                               parameter_overrides=[Parameter(k, value=v) for k, v in {**FAST_GP, **params}.items()])
    ros.add(node)
    return node


def walker(track_id, y=0.0, direction=1.0, n=25):
    t = 100.0 * track_id + np.arange(n) * 0.4
    xy = np.column_stack([direction * 1.3 * (t - t[0]) + (0.0 if direction > 0 else 30.0), np.full(n, y)])
    return Track(track_id, t, xy, np.tile([direction * 1.3, 0.0], (n, 1)))


def test_helpers():
    occ = speed_occupancy(np.array([[0.0, 1.0], [3.0, 1.0]]), np.array([[1, 1], [1, 0]]), 2.0)
    assert occ.tolist() == [[0, 50], [100, -1]]


@pytest.fixture(scope='module')
def track_bag(tmp_path_factory):
    """Ten minutes of the junction world, as the aggregator would publish them."""
    root = tmp_path_factory.mktemp('activity_bag')
    world = load_world('junction')
    tracks, labels = simulate_tracks(world, 900.0, seed=4)
    bag = write_completed_tracks_bag(tracks, root / 'bag')
    prior = world.write_prior(root / 'prior')
    return world, tracks, labels, bag, prior['road_map']


def test_learns_from_a_track_level_bag(ros, track_bag):
    world, tracks, labels, bag, road_map = track_bag
    node = make_node(ros, road_map_yaml=str(road_map), min_new_tracks=len(tracks), relearn_period=0.0)
    helper = ros.node('activity_test_helper')
    pub = helper.create_publisher(PointCloud2, topics.COMPLETED_TRACKS, TRACKS_QOS)
    got = {name: Collector() for name in ('layers', 'speed', 'markers', 'summary')}
    helper.create_subscription(PointCloud2, topics.ACTIVITY_LAYERS, got['layers'], MAP_QOS)
    helper.create_subscription(OccupancyGrid, topics.ACTIVITY_SPEED_GRID, got['speed'], MAP_QOS)
    helper.create_subscription(MarkerArray, topics.ACTIVITY_DIRECTION_MARKERS, got['markers'], MAP_QOS)
    helper.create_subscription(String, topics.ACTIVITY_SUMMARY, got['summary'], MAP_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 5.0)
    with BagReader(bag) as reader:
        messages = [m.msg for m in reader.messages([topics.COMPLETED_TRACKS])]
    assert len(messages) == len(tracks)
    # Replay paced like the bag (the TRACKS history is 100 deep): each message is taken in turn.
    for k, msg in enumerate(messages[:-1]):
        pub.publish(msg)
        assert ros.spin_until(lambda: len(node.tracks) == k + 1, 5.0)
    assert node._worker is None                          # not enough new tracks yet
    pub.publish(messages[-1])
    assert ros.spin_until(lambda: node._worker is not None, 5.0)
    # The executor keeps taking tracks while the worker learns (duplicates are ignored).
    pub.publish(messages[0])
    extra = encode_completed_tracks(tracks_to_points([walker(10 ** 6)]), 'map')
    pub.publish(extra)
    assert ros.spin_until(lambda: len(node.tracks) == len(tracks) + 1, 5.0)
    assert node.learn_count == 0 and node._worker.is_alive()
    assert ros.spin_until(lambda: all(len(c) for c in got.values()), 120.0), node.error_counts
    assert not node.error_counts

    layers = decode_grid_layers(got['layers'].last, required=ACTIVITY_LAYERS)
    _, geometry = load_map_server(road_map)
    assert layers.geometry.same_as(geometry)
    assert set(ACTIVITY_LAYERS) <= set(layers.layer_names)
    np.testing.assert_array_equal(layers['observed'], node.layers['observed'])
    # The direction field follows the simulated flows: on observed cells of the walkways and
    # crossings, the mean direction lies along the way (axial error), as the pedestrians walk.
    centres = geometry.cell_centres_flat()
    observed = layers['observed'].ravel() > 0
    errors = []
    for _kind, _, line, width in world.pedestrian_ways():
        for a, b in zip(line[:-1], line[1:]):
            d = b - a
            length = math.hypot(*d)
            if length < 1e-6:
                continue
            rel = centres - a
            along = rel @ d / length
            across = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]) / length
            on = observed & (along >= 0) & (along <= length) & (across <= 0.5 * width)
            errors.append(axial_angle_difference(layers['direction_mean'].ravel()[on], math.atan2(d[1], d[0])))
    errors = np.degrees(np.concatenate(errors))
    assert errors.size > 500
    # (Uniformly random directions would give a median of 45 deg.)
    assert np.median(errors) < 12.0 and np.percentile(errors, 75) < 30.0

    summary = json.loads(got['summary'].last.data)
    moving = int(np.sum(labels['true_class'] == 'moving'))
    assert abs(summary['moving'] - moving) <= 0.1 * moving
    assert summary['cluster_a'] + summary['cluster_b'] == summary['moving']
    assert summary['tracks_total'] == len(tracks)
    assert set(summary['hyperparameters']) == {'speed', 'vx', 'vy'}
    speed = got['speed'].last
    assert speed.info.width == geometry.width and speed.info.height == geometry.height
    values = np.array(speed.data, dtype=np.int8).reshape(geometry.shape)
    np.testing.assert_array_equal(values < 0, layers['observed'] == 0)
    arrows = [m for m in got['markers'].last.markers if m.ns == 'activity_direction']
    rows, _ = direction_arrow_cells(layers, node.params.arrow_spacing, node.params.max_arrows)
    assert len(arrows) == rows.size > 0


def test_bad_input_is_counted_and_duplicates_are_ignored(ros):
    node = make_node(ros, min_tracks=100)
    helper = ros.node('activity_bad_input')
    pub = helper.create_publisher(PointCloud2, topics.COMPLETED_TRACKS, TRACKS_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 5.0)
    good = encode_completed_tracks(tracks_to_points([walker(1), walker(2, y=5.0, direction=-1.0)]), 'map')
    pub.publish(good)
    pub.publish(good)
    pub.publish(encode_completed_tracks(tracks_to_points([walker(3)]), 'odom'))
    wrong = PointCloud2()
    wrong.header.frame_id = 'map'
    pub.publish(wrong)
    assert ros.spin_until(lambda: node.error_counts['wrong_frame'] == 1 and node.error_counts['bad_encoding'] == 1,
                          5.0), node.error_counts
    assert sorted(node.tracks) == [1, 2]


def test_tracks_are_read_from_the_store(ros, tmp_path):
    from pedsem_ros.perception.track_store import TrackStore
    store_path = tmp_path / 'tracks.sqlite'
    with TrackStore(store_path) as store:
        ids = [store.add(walker(k, y=0.3 * k, direction=1.0 if k % 2 else -1.0))[0] for k in range(12)]
    node = make_node(ros, store_path=str(store_path), min_tracks=12, min_new_tracks=1000, relearn_period=0.1,
                     width=80, height=40, origin_x=-5.0, origin_y=-5.0)
    assert sorted(node.tracks) == sorted(ids)
    # No new track arrives, but the store's tracks are new to the model: the timer learns them.
    assert ros.spin_until(lambda: node.learn_count == 1, 60.0), node.error_counts
    assert node.layers.geometry.width == 80 and node.layers.geometry.height == 40
    assert node.model.summary()['cluster_a'] == 6 and node.model.summary()['cluster_b'] == 6
    assert node.summary['moving'] == 12
    # The synchronous hook of replay: learns again at once and returns the layers.
    layers = node.learn_now()
    assert node.learn_count == 2 and layers is node.layers
    assert set(ACTIVITY_LAYERS) <= set(layers.layer_names)


def test_learn_now_without_moving_tracks_returns_none(ros):
    node = make_node(ros, relearn_period=0.0)
    assert node.learn_now() is None
    t = np.arange(30) * 0.4
    node._add_track(Track(1, t, np.zeros((30, 2)), np.zeros((30, 2))))    # standing: not moving
    assert node.learn_now() is None
    assert node.error_counts['learning_failed'] == 2 and node.learn_count == 0
