"""Both simulator generators end to end: datasets on disk, bags read back by pedsem_ros and by rosbags alone."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from pedsem_ros.bag import BagReader
from pedsem_ros.conversions.encoding import decode_completed_tracks, decode_ground_truth
from pedsem_ros.conversions.image import compressed_to_array
from pedsem_ros.conversions.pointcloud import pointcloud2_to_array
from pedsem_ros.core.geometry import quaternion_to_yaw
from pedsem_ros.core.grid import load_map_server
from pedsem_ros.core.tracks import points_to_tracks
from pedsem_ros.sim.cli import config_path, load_sensor_config
from pedsem_ros.sim.cli import main as cli_main
from pedsem_ros.sim.dataset import dataset_paths, load_ground_truth, read_track_labels
from pedsem_ros.sim.sensor_level import SensorSimConfig, generate_sensor_dataset
from pedsem_ros.sim.track_level import TrackSimParams, generate_track_dataset, run_track_simulation
from pedsem_ros.sim.world import load_world

SENSOR_TOPICS = {
    'scan': 'sensor_msgs/msg/LaserScan',
    'lidar/points': 'sensor_msgs/msg/PointCloud2',
    'camera/image_raw/compressed': 'sensor_msgs/msg/CompressedImage',
    'camera/camera_info': 'sensor_msgs/msg/CameraInfo',
    'odom': 'nav_msgs/msg/Odometry',
    'localization/pose': 'geometry_msgs/msg/PoseWithCovarianceStamped',
    'ground_truth/pedestrians': 'sensor_msgs/msg/PointCloud2',
    'ground_truth/pedestrians_base': 'sensor_msgs/msg/PointCloud2',
    'ground_truth/vehicle': 'nav_msgs/msg/Odometry',
}


@pytest.fixture(scope='module')
def junction():
    return load_world('junction')


@pytest.fixture(scope='module')
def sensor_dataset(junction, tmp_path_factory):
    out = tmp_path_factory.mktemp('sensors') / 'run'
    summary = generate_sensor_dataset(junction, out, duration_s=4.0, seed=11,
                                      config=SensorSimConfig(pedestrians={'arrival_rate_per_min': 30.0}))
    return out, summary


def _raw_messages(bag_dir):
    with BagReader(bag_dir) as reader:
        return [(m.topic, m.t_ns, m.msg) for m in reader.messages(raw=True)]


def test_sensor_dataset_layout_and_topics(sensor_dataset, junction):
    out, summary = sensor_dataset
    paths = dataset_paths(out)
    for f in (paths.road_map, paths.road_links, paths.layers, paths.entrance_exit_points, paths.world, paths.generator):
        assert f.exists(), f
    occ, geometry = load_map_server(paths.road_map)
    np.testing.assert_array_equal(occ == 0, junction.road_mask(geometry))
    grid, points = load_ground_truth(out)
    assert set(grid.layer_names) == {'road', 'path', 'entrance_exit', 'crossing', 'sidewalk'}
    assert len(points) == len(junction.entrance_exit_points())
    with BagReader(paths.bag) as reader:
        topics = reader.topics()
    assert {t: v[0] for t, v in topics.items()} == SENSOR_TOPICS
    # rates: 4 s at 15 Hz scans, 12.5 Hz clouds, 5 Hz images, 50 Hz odometry
    assert topics['scan'][1] == 60 and topics['lidar/points'][1] == 50
    assert topics['camera/image_raw/compressed'][1] == 20 == topics['camera/camera_info'][1]
    assert topics['odom'][1] == 201 and topics['ground_truth/vehicle'][1] == 201
    assert 20 <= topics['localization/pose'][1] <= 33
    assert summary.bag_bytes > 0 and summary.counts['scan'] == 60


def test_sensor_bag_contents_are_consistent(sensor_dataset):
    out, _ = sensor_dataset
    frames = {}
    gt_map = gt_base = truth = None
    with BagReader(dataset_paths(out).bag) as reader:
        for m in reader.messages():
            frames.setdefault(m.topic, m.msg.header.frame_id)
            stamp_ns = m.msg.header.stamp.sec * 1_000_000_000 + m.msg.header.stamp.nanosec
            assert stamp_ns == m.t_ns
            if m.topic == 'scan':
                assert len(m.msg.ranges) == 541 and m.msg.angle_increment == pytest.approx(math.radians(0.5))
            elif m.topic == 'lidar/points':
                cloud = pointcloud2_to_array(m.msg)
                assert cloud.dtype.names == ('x', 'y', 'z', 'intensity', 'ring')
                assert set(np.unique(cloud['ring'])) <= {0, 1, 2, 3}
            elif m.topic == 'camera/image_raw/compressed':
                pixels, encoding = compressed_to_array(m.msg)
                assert pixels.shape == (240, 320, 3)
            elif m.topic == 'ground_truth/pedestrians' and gt_map is None:
                gt_map = (m.t_ns, decode_ground_truth(m.msg))
            elif m.topic == 'ground_truth/pedestrians_base' and gt_base is None:
                gt_base = (m.t_ns, decode_ground_truth(m.msg))
            elif m.topic == 'ground_truth/vehicle' and gt_map is not None and truth is None and m.t_ns >= gt_map[0]:
                truth = m.msg
    assert frames['scan'] == 'laser' and frames['lidar/points'] == 'lidar'
    assert frames['camera/image_raw/compressed'] == 'camera_optical' and frames['odom'] == 'odom'
    assert frames['localization/pose'] == 'map' and frames['ground_truth/pedestrians'] == 'map'
    assert frames['ground_truth/pedestrians_base'] == 'base_link'
    # the base_link ground truth is the map ground truth seen from the true vehicle pose
    people_map, people_base = gt_map[1], gt_base[1]
    assert len(people_map) > 0 and np.array_equal(people_map['person_id'], people_base['person_id'])
    p = truth.pose.pose
    yaw = float(quaternion_to_yaw(np.array([p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w])))
    c, s = math.cos(yaw), math.sin(yaw)
    back_x = p.position.x + c * people_base['x'] - s * people_base['y']
    back_y = p.position.y + s * people_base['x'] + c * people_base['y']
    # (the vehicle message is up to 20 ms later: the vehicle moves < 0.1 m in that time)
    np.testing.assert_allclose(back_x, people_map['x'], atol=0.15)
    np.testing.assert_allclose(back_y, people_map['y'], atol=0.15)


def test_sensor_bag_opens_with_rosbags_alone(sensor_dataset):
    out, _ = sensor_dataset
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([dataset_paths(out).bag], default_typestore=typestore) as reader:
        counts = {}
        for conn, _t_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == 'scan':
                assert len(msg.ranges) == 541
        assert set(counts) == set(SENSOR_TOPICS)


def test_same_seed_gives_the_same_bag(sensor_dataset, junction, tmp_path):
    out, _ = sensor_dataset
    cfg = SensorSimConfig(pedestrians={'arrival_rate_per_min': 30.0})
    again = generate_sensor_dataset(junction, tmp_path / 'again', duration_s=4.0, seed=11, config=cfg)
    a = _raw_messages(dataset_paths(out).bag)
    b = _raw_messages(dataset_paths(again.root).bag)
    assert len(a) == len(b)
    assert all(x == y for x, y in zip(a, b))
    other = generate_sensor_dataset(junction, tmp_path / 'other', duration_s=4.0, seed=12, config=cfg)
    c = _raw_messages(dataset_paths(other.root).bag)
    assert any(x != y for x, y in zip(a, c) if x[0] == 'scan')


def test_track_level_mix_labels_and_determinism():
    run = run_track_simulation('campus', 1800.0, seed=3)
    counts = run.class_counts()
    total = sum(counts.values())
    assert total > 150
    # defaults near the paper's mix: about two thirds moving, a few per cent static, the rest noisy
    assert 0.55 < counts['moving'] / total < 0.78
    assert 0.005 < counts['static'] / total < 0.08
    assert 0.22 < counts['noisy'] / total < 0.38
    labels = run.labels
    assert [t.track_id for t in run.tracks] == list(labels['track_id'])
    ends = [t.t[-1] for t in run.tracks]
    assert ends == sorted(ends)                              # ids in order of completion
    moving = labels['true_class'] == 'moving'
    assert set(np.unique(labels['direction_group'][moving])) == {0, 1}
    assert np.all(labels['direction_group'][~moving] == -1)
    assert np.all(labels['agent_id'][labels['agent_id'] < 0] == -1)
    # moving tracks walk at pedestrian speeds; static tracks barely move
    speeds = np.concatenate([t.speed for t, m in zip(run.tracks, moving) if m])
    assert 1.0 < np.median(speeds) < 1.6
    for t, l in zip(run.tracks, labels):
        assert np.all(np.diff(t.t) > 0)
        if l['true_class'] == 'static':
            assert np.hypot(*(t.xy[-1] - t.xy[0])) < 2.0
    first = run_track_simulation('campus', 600.0, seed=4)
    again = run_track_simulation('campus', 600.0, seed=4)
    assert len(again.tracks) == len(first.tracks) > 0
    assert all(np.array_equal(a.xy, b.xy) and np.array_equal(a.t, b.t) for a, b in zip(first.tracks, again.tracks))
    np.testing.assert_array_equal(first.labels, again.labels)
    # the mix is tunable
    fewer = run_track_simulation('campus', 900.0, seed=3, noisy_fraction=0.1)
    c2 = fewer.class_counts()
    assert c2['noisy'] / sum(c2.values()) < 0.2


def test_track_dataset_round_trips_through_the_bag(tmp_path):
    run = generate_track_dataset('junction', tmp_path / 'tracks', duration_s=900.0, seed=2)
    paths = dataset_paths(tmp_path / 'tracks')
    labels = read_track_labels(paths.tracks_csv)
    np.testing.assert_array_equal(labels, run.labels)
    received = []
    with BagReader(paths.bag) as reader:
        assert reader.topics() == {'pedestrians/completed_tracks': ('sensor_msgs/msg/PointCloud2', len(run.tracks))}
        for m in reader.messages():
            assert m.msg.header.frame_id == 'map'
            received.extend(points_to_tracks(decode_completed_tracks(m.msg)))
    assert [t.track_id for t in received] == [t.track_id for t in run.tracks]
    for got, sent in zip(received, run.tracks):
        np.testing.assert_allclose(got.xy, sent.xy, atol=1e-4)
        np.testing.assert_allclose(got.t, sent.t)
        assert m.t_ns >= int(sent.t[-1] * 1e9)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([paths.bag], default_typestore=typestore) as reader:
        n = sum(1 for _ in reader.messages())
    assert n == len(run.tracks)
    meta = yaml.safe_load(paths.generator.read_text())
    assert meta['generator'] == 'tracks' and meta['seed'] == 2


def test_cli_and_profiles(tmp_path, capsys):
    default = load_sensor_config(config_path(), 'default')
    assert default == SensorSimConfig()                     # config/simulator.yaml spells out the code defaults
    demo = load_sensor_config(config_path(), 'demo')
    assert demo.laser.intensities is False and demo.lidar.resolution_deg == 0.5
    assert demo.lidar.rate_hz == 12.5                       # inherited from the default profile
    assert cli_main(['tracks', '--world', 'junction', '--duration', '300', '--seed', '1', '--out',
                     str(tmp_path / 't')]) == 0
    assert 'completed tracks' in capsys.readouterr().out
    assert cli_main(['simulate', 'prior', '--world', 'junction', '--out', str(tmp_path / 'p')]) == 0
    assert (tmp_path / 'p' / 'prior' / 'road_links.yaml').exists()
    # refusing to overwrite an existing dataset is a clean error
    assert cli_main(['prior', '--world', 'junction', '--out', str(tmp_path / 'p')]) == 1
    assert TrackSimParams.with_overrides(standing_fraction=0.2).pedestrians == {'standing_fraction': 0.2}
    with pytest.raises(ValueError, match='unknown track-level parameter'):
        TrackSimParams.with_overrides(colour='red')


def test_track_dataset_is_byte_identical_for_the_same_seed(tmp_path):
    """Same world, duration and seed: the same files, byte for byte (bag, labels, prior, truth)."""
    roots = [tmp_path / name for name in ('first', 'second')]
    for root in roots:
        generate_track_dataset('campus', root, duration_s=600.0, seed=4)
    files = sorted(p.relative_to(roots[0]) for p in roots[0].rglob('*') if p.is_file())
    assert any(str(f).startswith('bag/') and str(f).endswith('.mcap') for f in files)
    assert files == sorted(p.relative_to(roots[1]) for p in roots[1].rglob('*') if p.is_file())
    different = [str(f) for f in files if (roots[0] / f).read_bytes() != (roots[1] / f).read_bytes()]
    assert not different, f'differ between two runs: {different}'
