"""Bag I/O: rosbag2 writing (mcap, sqlite3), reading ours and real bags, ROS 1, corrupt input."""
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import LaserScan

from pedsem_ros.bag import BagError, BagReader, BagWriter, message_class, msgtype_of
from pedsem_ros.conversions.encoding import DETECTION_DTYPE, encode_detections
from pedsem_ros.conversions.time import to_time_msg


def scan(i: int) -> LaserScan:
    msg = LaserScan()
    msg.header.frame_id = 'laser'
    msg.header.stamp = to_time_msg(100.0 + 0.1 * i)
    msg.angle_min, msg.angle_max, msg.angle_increment = -1.0, 1.0, 0.5
    msg.range_max = 30.0
    msg.ranges = [float(i), 2.0, float('inf'), float('nan'), 0.0]
    return msg


def odom(i: int) -> Odometry:
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
    msg.header.stamp = to_time_msg(100.0 + 0.02 * i)
    msg.pose.pose.position.x = 0.1 * i
    msg.pose.pose.orientation.w = 1.0
    msg.pose.covariance[0] = 0.01 * i
    return msg


def write_bag(path: Path, storage: str) -> list[tuple[str, int]]:
    expected = []
    with BagWriter(path, storage=storage) as bag:
        for i in range(5):
            bag.write('scan', scan(i), 1_000 + 100 * i)
            expected.append(('scan', 1_000 + 100 * i))
        for i in range(12):
            bag.write('odom', odom(i), 1_010 + 40 * i)
            expected.append(('odom', 1_010 + 40 * i))
        detections = np.zeros(2, dtype=DETECTION_DTYPE)
        detections['x'] = (1.0, 2.0)
        bag.write('pedestrians/detections', encode_detections(detections), 1_050)
        expected.append(('pedestrians/detections', 1_050))
    return sorted(expected, key=lambda e: e[1])


def nan_equal(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_write_then_read_in_timestamp_order(tmp_path, storage):
    expected = write_bag(tmp_path / 'bag', storage)
    with BagReader(tmp_path / 'bag') as bag:
        assert bag.topics() == {'scan': ('sensor_msgs/msg/LaserScan', 5), 'odom': ('nav_msgs/msg/Odometry', 12),
                                'pedestrians/detections': ('sensor_msgs/msg/PointCloud2', 1)}
        messages = list(bag.messages())
    assert [(m.topic, m.t_ns) for m in messages] == expected
    scans = [m.msg for m in messages if m.topic == 'scan']
    assert isinstance(scans[0], LaserScan)
    for i, msg in enumerate(scans):
        reference = scan(i)
        assert msg.header == reference.header and nan_equal(msg.ranges, reference.ranges)
    odoms = [m.msg for m in messages if m.topic == 'odom']
    assert odoms == [odom(i) for i in range(12)]
    with BagReader(tmp_path / 'bag') as bag:
        only = list(bag.messages(topics=['odom'], start_ns=1_090, stop_ns=1_200))
    assert [m.t_ns for m in only] == [1_090, 1_130, 1_170]


def test_rosbags_alone_reads_what_we_wrote(tmp_path):
    write_bag(tmp_path / 'bag', 'mcap')
    store = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([tmp_path / 'bag'], default_typestore=store) as reader:
        got = [(c.topic, reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages()]
    first_scan = next(m for t, m in got if t == 'scan')
    assert first_scan.header.frame_id == 'laser' and nan_equal(first_scan.ranges, scan(0).ranges)
    last_odom = [m for t, m in got if t == 'odom'][-1]
    assert last_odom.pose.pose.position.x == pytest.approx(1.1) and last_odom.child_frame_id == 'base_link'


def test_several_bags_merge_in_timestamp_order(tmp_path):
    with BagWriter(tmp_path / 'a') as bag:
        for t in (10, 30, 50):
            bag.write('scan', scan(t), t)
    with BagWriter(tmp_path / 'b', storage='sqlite3') as bag:
        for t in (20, 40):
            bag.write('scan', scan(t), t)
    with BagReader([tmp_path / 'a', tmp_path / 'b']) as bag:
        assert [m.t_ns for m in bag.messages()] == [10, 20, 30, 40, 50]
        assert bag.message_count() == 5 and (bag.start_ns, bag.end_ns) == (10, 50)


def test_corrupt_truncated_and_missing_bags(tmp_path):
    with pytest.raises(BagError, match='does not exist'):
        BagReader(tmp_path / 'nothing')
    write_bag(tmp_path / 'bag', 'mcap')
    mcap = next((tmp_path / 'bag').glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError):
        with BagReader(tmp_path / 'bag') as bag:
            list(bag.messages())
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 99}')
    with pytest.raises(BagError, match='cannot open'):
        BagReader(tmp_path / 'junk').open()
    with pytest.raises(BagError, match='exists'):
        BagWriter(tmp_path / 'bag')


def test_type_helpers():
    assert message_class('sensor_msgs/msg/LaserScan') is LaserScan
    assert message_class('leg_tracker/msg/Person') is None
    assert msgtype_of(PoseArray()) == 'geometry_msgs/msg/PoseArray'
    with pytest.raises(BagError):
        msgtype_of(object())


def test_reads_real_ros2_bag_with_custom_type(shared_data):
    path = shared_data / 'laser' / 'person_following_outdoor_1'
    if not path.exists():
        pytest.skip(f'{path} is absent')
    with BagReader(path) as bag:
        topics = bag.topics()
        assert topics['/scan_base2'] == ('sensor_msgs/msg/LaserScan', 7170)
        assert topics['/ground_truth_people_tracks'] == ('leg_tracker/msg/Person', 6179)
        stamps, scans, people = [], 0, []
        for m in bag.messages():
            stamps.append(m.t_ns)
            if m.topic == '/scan_base2':
                scans += 1
                if scans == 1:
                    assert isinstance(m.msg, LaserScan) and m.msg.header.frame_id == 'base_laser_link'
                    assert len(m.msg.ranges) == 245
            else:
                people.append(m.msg)
    assert scans == 7170 and len(people) == 6179
    assert stamps == sorted(stamps)
    # The custom type is decoded from the bag's embedded definition.
    assert hasattr(people[0], 'pose') and hasattr(people[0], 'id')
    assert np.isfinite(people[0].pose.position.x)


def test_reads_real_ros1_bag_as_rclpy_messages(shared_data):
    path = shared_data / 'laser' / 'leg_training_scans' / 'positive_1_extracted.bag'
    if not path.exists():
        pytest.skip(f'{path} is absent')
    with BagReader(path) as bag:
        seen = {}
        for m in bag.messages(topics=['/training_scan', '/leg_cluster_positions']):
            seen.setdefault(m.topic, m.msg)
    assert isinstance(seen['/training_scan'], LaserScan) and len(seen['/training_scan'].ranges) > 100
    assert isinstance(seen['/leg_cluster_positions'], PoseArray)
    assert seen['/training_scan'].header.frame_id


def test_canonical_compressed_writer_is_byte_deterministic(tmp_path):
    # Same bag name in two folders: rosbags embeds the file name in the mcap's metadata.
    for run in ('one', 'two'):
        (tmp_path / run).mkdir()
        with BagWriter(tmp_path / run / 'bag', canonical=True, compression='zstd') as bag:
            for i in range(20):
                bag.write('odom', odom(i), 1_000 + i)
                bag.write('scan', scan(i), 1_000 + i)
    one, two = ((tmp_path / run / 'bag' / 'bag.mcap').read_bytes() for run in ('one', 'two'))
    assert one == two
    with BagReader(tmp_path / 'one' / 'bag') as bag:
        odoms = [m.msg for m in bag.messages(topics=['odom'])]
    assert odoms == [odom(i) for i in range(20)]
    with pytest.raises(BagError, match='compression'):
        BagWriter(tmp_path / 'three', compression='lz4')
