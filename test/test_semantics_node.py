"""semantic_mapper_node in process: activity layers + road prior in, every semantic topic out."""
from pathlib import Path

import numpy as np
import pytest
from nav_msgs.msg import OccupancyGrid
from rclpy.parameter import Parameter
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from pedsem_ros import topics
from pedsem_ros.conversions.encoding import decode_grid_layers, encode_grid_layers
from pedsem_ros.conversions.occupancy import grid_to_occupancy_msg, occupancy_msg_to_grid
from pedsem_ros.core.grid import OCC_FREE, OCC_OCCUPIED, GridGeometry, GridMap, load_map_server, save_map_server
from pedsem_ros.nodes.qos import MAP_QOS
from pedsem_ros.nodes.semantic_mapper import SemanticMapperNode
from pedsem_ros.semantics.road_prior import build_road_prior, save_road_links
from pedsem_ros.semantics.semantic_map import BINARY_LAYERS, SemanticConfig, SemanticMapper
from pedsem_ros.semantics.synthetic import junction_scene
from pedsem_ros.testing import Collector


@pytest.fixture(scope='module')
def scene():
    return junction_scene(n_tracks=200, seed=1, size=(80.0, 40.0))


def _write_prior(scene, directory: Path) -> tuple[Path, Path]:
    occupancy = np.where(scene.road, OCC_FREE, OCC_OCCUPIED).astype(np.int8)
    road_yaml = save_map_server(directory / 'road_map.yaml', occupancy, scene.geometry)
    links_yaml = save_road_links(directory / 'road_links.yaml', scene.links)
    return road_yaml, links_yaml


def _subscribe_all(ros):
    probe = ros.node('probe')
    received = {}
    for name in BINARY_LAYERS:
        for topic in (topics.semantic_layer_topic(name), topics.semantic_probability_topic(name)):
            received[topic] = Collector()
            probe.create_subscription(OccupancyGrid, topic, received[topic], MAP_QOS)
    received[topics.SEMANTIC_LAYERS] = Collector()
    probe.create_subscription(PointCloud2, topics.SEMANTIC_LAYERS, received[topics.SEMANTIC_LAYERS], MAP_QOS)
    received[topics.SEMANTIC_ENTRANCE_EXIT_OBJECTS] = Collector()
    probe.create_subscription(MarkerArray, topics.SEMANTIC_ENTRANCE_EXIT_OBJECTS,
                              received[topics.SEMANTIC_ENTRANCE_EXIT_OBJECTS], MAP_QOS)
    return probe, received


def test_node_publishes_every_layer_from_files(ros, scene, tmp_path):
    road_yaml, links_yaml = _write_prior(scene, tmp_path)
    out = tmp_path / 'out'
    node = ros.add(SemanticMapperNode(context=ros.context, parameter_overrides=[
        Parameter('road_map_yaml', value=str(road_yaml)), Parameter('road_links_yaml', value=str(links_yaml)),
        Parameter('save_directory', value=str(out))]))
    probe, received = _subscribe_all(ros)
    publisher = probe.create_publisher(PointCloud2, topics.ACTIVITY_LAYERS, MAP_QOS)
    publisher.publish(encode_grid_layers(scene.activity))
    assert ros.spin_until(lambda: all(c.messages for c in received.values()), timeout=20.0), \
        {k: len(c.messages) for k, c in received.items()}
    assert not node.error_counts

    expected = SemanticMapper(SemanticConfig()).run(scene.activity, build_road_prior(scene.road, scene.geometry,
                                                                                     scene.links))
    for name in BINARY_LAYERS:
        values, geometry = occupancy_msg_to_grid(received[topics.semantic_layer_topic(name)].messages[-1])
        assert geometry.same_as(scene.geometry)
        truth = np.where(np.isnan(expected.grid[name]), -1, np.where(expected.grid[name] > 0.5, 100, 0))
        np.testing.assert_array_equal(values, truth)
        assert set(np.unique(values)) <= {-1, 0, 100}
        probability, _ = occupancy_msg_to_grid(received[topics.semantic_probability_topic(name)].messages[-1])
        assert probability.min() >= -1 and probability.max() <= 100
    layers = decode_grid_layers(received[topics.SEMANTIC_LAYERS].messages[-1])
    assert sorted(layers.layer_names) == sorted(['p_path', 'p_entrance_exit', 'p_crossing', 'p_sidewalk', 'intensity'])
    np.testing.assert_array_equal(layers['p_crossing'], expected.grid['p_crossing'])
    markers = received[topics.SEMANTIC_ENTRANCE_EXIT_OBJECTS].messages[-1].markers
    cylinders = [m for m in markers if m.ns == 'entrance_exit']
    assert len(cylinders) == len(expected.ee_objects) >= 2
    assert [m.id for m in cylinders] == list(range(len(cylinders)))
    # Saved files: a map_server pair per layer and per probability, the objects and a picture.
    occupancy, geometry = load_map_server(out / 'path.yaml')
    assert geometry.same_as(scene.geometry)
    np.testing.assert_array_equal(occupancy == 100, expected.grid['path'] > 0.5)
    assert (out / 'crossing_probability.pgm').exists() and (out / 'entrance_exit_objects.yaml').exists()
    assert (out / 'semantic_map.png').stat().st_size > 1000
    # The hooks pedsem replay uses: how many results, and saving the latest elsewhere.
    assert node.result_count == 1
    files = node.save_outputs(tmp_path / 'again')
    assert files['path'].exists() and files['picture'].exists()
    assert sorted(p.name for p in (tmp_path / 'again').iterdir()) == sorted(p.name for p in out.iterdir())


def test_node_takes_the_road_prior_from_a_topic_and_rejects_mismatches(ros, scene, tmp_path):
    _, links_yaml = _write_prior(scene, tmp_path)
    node = ros.add(SemanticMapperNode(context=ros.context, parameter_overrides=[
        Parameter('road_links_yaml', value=str(links_yaml))]))
    probe, received = _subscribe_all(ros)
    road_pub = probe.create_publisher(OccupancyGrid, topics.ROAD_PRIOR_GRID, MAP_QOS)
    activity_pub = probe.create_publisher(PointCloud2, topics.ACTIVITY_LAYERS, MAP_QOS)
    # Activity on another geometry: refused and counted, nothing published.
    g = scene.geometry
    shifted = GridMap(GridGeometry(g.resolution, g.width, g.height, g.origin_x + 1.0, g.origin_y),
                      {name: scene.activity[name] for name in scene.activity})
    occupancy = np.where(scene.road, OCC_FREE, OCC_OCCUPIED).astype(np.int8)
    road_pub.publish(grid_to_occupancy_msg(occupancy, g))
    assert ros.spin_until(lambda: node.road is not None, timeout=10.0)
    activity_pub.publish(encode_grid_layers(shifted))
    assert ros.spin_until(lambda: node.error_counts['geometry_mismatch'] == 1, timeout=10.0)
    assert node.result is None and node.save_outputs(tmp_path / 'none') == {}
    # Then matching activity: every layer comes out.
    activity_pub.publish(encode_grid_layers(scene.activity))
    assert ros.spin_until(lambda: all(c.messages for c in received.values()), timeout=20.0)
    assert node.recomputations == 1
    # An activity grid without the track counts is a bad encoding, counted and skipped.
    partial = GridMap(g, {'direction_mean': scene.activity['direction_mean']})
    activity_pub.publish(encode_grid_layers(partial))
    assert ros.spin_until(lambda: node.error_counts['bad_encoding'] == 1, timeout=10.0)
    assert node.recomputations == 1


def test_node_maps_with_the_exposure_of_the_localisation_poses(ros, scene, tmp_path):
    """With a sensor range set, the localisation poses make the exposure grid: the layers equal the
    core's with that exposure, and the cells never in view are unknown (-1)."""
    import math

    from geometry_msgs.msg import PoseWithCovarianceStamped

    from pedsem_ros.core.geometry import yaw_to_quaternion
    from pedsem_ros.semantics.exposure import sensor_exposure

    road_yaml, links_yaml = _write_prior(scene, tmp_path)
    node = ros.add(SemanticMapperNode(context=ros.context, parameter_overrides=[
        Parameter('road_map_yaml', value=str(road_yaml)), Parameter('road_links_yaml', value=str(links_yaml)),
        Parameter('exposure_sensor_range', value=25.0), Parameter('exposure_sensor_fov_deg', value=120.0)]))
    probe, received = _subscribe_all(ros)
    poses = probe.create_publisher(PoseWithCovarianceStamped, topics.LOCALIZATION_POSE, MAP_QOS)
    # The vehicle drives along the map's lower edge, facing +x, for 40 s at 2 m/s (one pose a
    # second: fewer than the subscription's queue of 50, so none is dropped before the spin).
    times = np.arange(0.0, 40.0, 1.0)
    x0, y0 = scene.geometry.origin_x + 1.0, scene.geometry.origin_y + 1.0
    for t in times:
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = 'map'
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(100 + t), int(round((t % 1.0) * 1e9))
        msg.pose.pose.position.x, msg.pose.pose.position.y = x0 + 2.0 * t, y0
        q = yaw_to_quaternion(0.0)
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = float(q[2]), float(q[3])
        poses.publish(msg)
    assert ros.spin_until(lambda: len(node.poses) == times.size, timeout=20.0), len(node.poses)
    publisher = probe.create_publisher(PointCloud2, topics.ACTIVITY_LAYERS, MAP_QOS)
    publisher.publish(encode_grid_layers(scene.activity))
    assert ros.spin_until(lambda: all(c.messages for c in received.values()), timeout=20.0)
    assert not node.error_counts
    exposure = sensor_exposure(times + 100.0, x0 + 2.0 * times, np.full(times.size, y0), np.zeros(times.size),
                               scene.geometry, 25.0, math.radians(120.0))
    expected = SemanticMapper(SemanticConfig()).run(
        scene.activity, build_road_prior(scene.road, scene.geometry, scene.links), exposure)
    path, _ = occupancy_msg_to_grid(received[topics.semantic_layer_topic('path')].messages[-1])
    truth = np.where(np.isnan(expected.grid['path']), -1, np.where(expected.grid['path'] > 0.5, 100, 0))
    np.testing.assert_array_equal(path, truth)
    assert np.all(path[exposure == 0.0] == -1) and np.any(path == 100)
