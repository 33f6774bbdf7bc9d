"""Learner + mapper in process on a track-level bag: every semantic layer comes out and is right.

A 20-minute track-level campus run is simulated into a bag of completed tracks (the
aggregator's output), read back, learned by the activity model (fixed GP hyperparameters to keep
the test short) and published as ``activity/layers`` to a ``semantic_mapper_node`` that reads the
run's road prior files. The published layers must equal the core's and agree with the run's
ground truth.
"""

import numpy as np
import pytest
from nav_msgs.msg import OccupancyGrid
from rclpy.parameter import Parameter
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from pedsem_ros import topics
from pedsem_ros.bag import BagReader
from pedsem_ros.conversions.encoding import decode_completed_tracks, encode_grid_layers
from pedsem_ros.conversions.occupancy import occupancy_msg_to_grid
from pedsem_ros.core.tracks import points_to_tracks
from pedsem_ros.evaluation.semantic_metrics import layer_metrics
from pedsem_ros.nodes.qos import MAP_QOS
from pedsem_ros.nodes.semantic_mapper import SemanticMapperNode
from pedsem_ros.semantics.road_prior import load_road_prior
from pedsem_ros.semantics.semantic_map import BINARY_LAYERS, SemanticConfig, SemanticMapper
from pedsem_ros.sim.dataset import load_ground_truth
from pedsem_ros.testing import Collector


@pytest.fixture(scope='module')
def learned(tmp_path_factory):
    from pedsem_ros.activity.activity_model import ActivityModel
    from pedsem_ros.sim.track_level import generate_track_dataset

    root = tmp_path_factory.mktemp('track_level') / 'campus_20min'
    generate_track_dataset('campus', root, duration_s=1200.0, seed=3, compress=False)
    tracks = {}
    with BagReader(root / 'bag') as reader:
        for item in reader.messages([topics.COMPLETED_TRACKS]):
            for track in points_to_tracks(decode_completed_tracks(item.msg)):
                tracks.setdefault(track.track_id, track)
    prior = load_road_prior(root / 'prior' / 'road_map.yaml', root / 'prior' / 'road_links.yaml')
    model = ActivityModel(gp_params={'optimize': False, 'length_scale': 1.5}).fit(list(tracks.values()))
    return root, prior, model.predict_layers(prior.geometry)


def test_learner_and_mapper_publish_every_layer(ros, learned):
    root, prior, activity = learned
    config = {'expected_count': 2.0}
    node = ros.add(SemanticMapperNode(context=ros.context, parameter_overrides=[
        Parameter('road_map_yaml', value=str(root / 'prior' / 'road_map.yaml')),
        Parameter('road_links_yaml', value=str(root / 'prior' / 'road_links.yaml')),
        *[Parameter(k, value=v) for k, v in config.items()]]))
    probe = ros.node('probe')
    grids = {name: Collector() for name in BINARY_LAYERS}
    for name, collector in grids.items():
        probe.create_subscription(OccupancyGrid, topics.semantic_layer_topic(name), collector, MAP_QOS)
    markers = Collector()
    probe.create_subscription(MarkerArray, topics.SEMANTIC_ENTRANCE_EXIT_OBJECTS, markers, MAP_QOS)
    probe.create_publisher(PointCloud2, topics.ACTIVITY_LAYERS, MAP_QOS).publish(encode_grid_layers(activity))
    assert ros.spin_until(lambda: all(c.messages for c in grids.values()) and markers.messages, timeout=30.0)
    assert not node.error_counts

    expected = SemanticMapper(SemanticConfig(**config)).run(activity, prior)
    truth, _ = load_ground_truth(root)
    observed = activity['observed'] > 0.5
    for name in BINARY_LAYERS:
        values, geometry = occupancy_msg_to_grid(grids[name].messages[-1])
        assert geometry.same_as(prior.geometry)
        np.testing.assert_array_equal(values == 100, np.nan_to_num(expected.grid[name]) > 0.5)
        assert np.all((values == -1) == np.isnan(expected.grid[name]))
    # Twenty minutes of tracks see only part of the campus, but what is labelled is right.
    path = layer_metrics(expected.grid['path'], truth['path'])
    assert path.true_positive > 50 and path.precision > 0.8
    sidewalk = layer_metrics(expected.grid['sidewalk'], truth['sidewalk'])
    assert sidewalk.true_positive > 30 and sidewalk.precision > 0.75
    # Every path cell lies where the activity model has support.
    assert np.all(observed[np.nan_to_num(expected.grid['path']) > 0.5])
    assert len([m for m in markers.messages[-1].markers if m.ns == 'entrance_exit']) == len(expected.ee_objects)
