"""CDR views and the CDR cloud encoder, checked against rclpy's own (de)serialisation."""
import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import PointCloud2

from pedsem_ros.conversions import cdr
from pedsem_ros.conversions.encoding import (
    DETECTION_DTYPE,
    TRACK_DTYPE,
    decode_tracks,
    encode_detections,
    encode_tracks,
)
from pedsem_ros.conversions.pointcloud import array_to_pointcloud2, pointcloud2_to_array
from pedsem_ros.conversions.time import to_time_msg


def _random_odometry(rng, frame_id, child):
    msg = Odometry()
    msg.header.frame_id = frame_id
    msg.child_frame_id = child
    msg.header.stamp.sec = int(rng.integers(0, 2 ** 31 - 1))
    msg.header.stamp.nanosec = int(rng.integers(0, 10 ** 9))
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(v) for v in rng.normal(size=3) * 100)
    q.x, q.y, q.z, q.w = (float(v) for v in rng.normal(size=4))
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = (float(v) for v in rng.normal(size=6))
    msg.pose.covariance = rng.normal(size=36)
    msg.twist.covariance = rng.normal(size=36)
    return msg


def _same_odometry(view, msg):
    assert view.header.stamp.sec == msg.header.stamp.sec and view.header.stamp.nanosec == msg.header.stamp.nanosec
    assert view.header.frame_id == msg.header.frame_id and view.child_frame_id == msg.child_frame_id
    for a, b in ((view.pose.pose.position, msg.pose.pose.position), (view.twist.twist.linear, msg.twist.twist.linear),
                 (view.twist.twist.angular, msg.twist.twist.angular)):
        assert (a.x, a.y, a.z) == (b.x, b.y, b.z)
    qa, qb = view.pose.pose.orientation, msg.pose.pose.orientation
    assert (qa.x, qa.y, qa.z, qa.w) == (qb.x, qb.y, qb.z, qb.w)
    np.testing.assert_array_equal(view.pose.covariance, msg.pose.covariance)
    np.testing.assert_array_equal(view.twist.covariance, msg.twist.covariance)


@pytest.mark.parametrize('frame_id,child', [('odom', 'base_link'), ('', ''), ('o', 'bl'), ('odöm', 'x' * 13)])
def test_odometry_view_equals_rclpy_for_every_string_alignment(frame_id, child):
    """The frame-id lengths move the doubles' 8-byte alignment: each padding case decodes exactly."""
    rng = np.random.default_rng(len(frame_id) * 31 + len(child))
    for _ in range(5):
        msg = _random_odometry(rng, frame_id, child)
        _same_odometry(cdr.decode_odometry(serialize_message(msg)), msg)


def test_big_endian_odometry_decodes():
    """rosbags writes big-endian CDR on request; the view reads that byte order too."""
    store = get_typestore(Stores.ROS2_JAZZY)
    msg = _random_odometry(np.random.default_rng(3), 'odom', 'base_link')
    little = store.deserialize_cdr(serialize_message(msg), 'nav_msgs/msg/Odometry')
    big = store.serialize_cdr(little, 'nav_msgs/msg/Odometry', little_endian=False)
    assert bytes(big[:2]) == b'\x00\x00'
    _same_odometry(cdr.decode_odometry(bytes(big)), msg)


def test_pose_with_covariance_stamped_view():
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = 'map'
    msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 123
    msg.pose.pose.position.x, msg.pose.pose.position.y = 12.5, -3.25
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(0.3), math.cos(0.3)
    msg.pose.covariance = np.arange(36, dtype=float)
    view = cdr.decode_pose_with_covariance_stamped(serialize_message(msg))
    assert view.header == cdr.Header(cdr.Time(7, 123), 'map')
    assert view.pose.pose.position == cdr.Point(12.5, -3.25, 0.0)
    assert view.pose.pose.orientation == cdr.Quaternion(0.0, 0.0, math.sin(0.3), math.cos(0.3))
    np.testing.assert_array_equal(view.pose.covariance, np.arange(36.0))


@pytest.mark.parametrize('frame_id', ['', 'b', 'base_link', 'a_longer_frame_name'])
def test_pointcloud_view_decodes_to_the_same_array(frame_id):
    rng = np.random.default_rng(len(frame_id))
    dtype = np.dtype([('x', '<f4'), ('y', '<f4'), ('flag', 'u1'), ('id', '<u4'), ('v', '<f8', (2,))])
    points = np.zeros(17, dtype)
    for name in dtype.names:
        points[name] = rng.normal(size=points[name].shape) * 10
    msg = array_to_pointcloud2(points, frame_id=frame_id, stamp=to_time_msg(12.75), is_dense=False)
    for _ in range(2):   # parsed, then matched against the remembered layout
        view = cdr.decode_pointcloud2(serialize_message(msg))
        assert view.header.frame_id == frame_id
        assert (view.header.stamp.sec, view.header.stamp.nanosec) == (12, 75 * 10 ** 7)
        assert (view.height, view.width, view.point_step, view.row_step) == (1, 17, msg.point_step, msg.row_step)
        assert [tuple(f) for f in view.fields] == [(f.name, f.offset, f.datatype, f.count) for f in msg.fields]
        assert view.is_dense is False and view.is_bigendian is False
        np.testing.assert_array_equal(pointcloud2_to_array(view), pointcloud2_to_array(msg))


def test_serialized_encoders_give_the_message_of_the_object_encoders():
    rng = np.random.default_rng(5)
    tracks = np.zeros(6, TRACK_DTYPE)
    for name in TRACK_DTYPE.names:
        tracks[name] = rng.integers(0, 50, size=6)
    detections = np.zeros(0, DETECTION_DTYPE)   # an empty message too
    for encode, rows, frame in ((encode_tracks, tracks, 'odom'), (encode_detections, detections, 'base_link')):
        stamp = to_time_msg(1234.5678)
        data = encode(rows, frame_id=frame, stamp=stamp, serialized=True)
        assert isinstance(data, bytes)
        assert deserialize_message(data, PointCloud2) == encode(rows, frame_id=frame, stamp=stamp)
        other = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(data, 'sensor_msgs/msg/PointCloud2')  # as Foxglove
        assert other.header.frame_id == frame and other.width == len(rows)
    np.testing.assert_array_equal(decode_tracks(cdr.decode_pointcloud2(encode_tracks(tracks, serialized=True))),
                                  tracks)


@pytest.mark.parametrize('cut', [0, 3, 4, 9, 20, 60, -1])
def test_truncated_or_garbage_bytes_raise_cdr_error(cut):
    good = encode_tracks(np.zeros(3, TRACK_DTYPE), serialized=True)
    with pytest.raises(cdr.CdrError):
        cdr.decode_pointcloud2(good[:cut])
    with pytest.raises(cdr.CdrError):
        cdr.decode_odometry(serialize_message(Odometry())[:cut])
    with pytest.raises(cdr.CdrError):
        cdr.decode_pointcloud2(b'\x00\x01\x00\x00' + b'\xff' * 7)


def test_other_encapsulations_are_left_to_rclpy():
    data = bytearray(serialize_message(Odometry()))
    data[1] = 0x07   # XCDR2 little endian
    with pytest.raises(cdr.CdrUnsupported):
        cdr.decode_odometry(bytes(data))


def test_view_reader_hands_other_encapsulations_to_the_deserializer():
    from std_msgs.msg import String
    seen = []
    read = cdr.view_reader(Odometry, lambda data, kind: seen.append(kind) or 'rclpy object')
    data = bytearray(serialize_message(Odometry()))
    data[1] = 0x07
    assert read(bytes(data)) == 'rclpy object' and seen == [Odometry]
    assert isinstance(read(serialize_message(Odometry())), cdr.Odometry) and len(seen) == 1
    assert cdr.view_reader(String, deserialize_message) is None


@pytest.mark.parametrize('frame_id', ['laser', '', 'las', 'l' * 6])
@pytest.mark.parametrize('n_intensities', [0, 5])
def test_laserscan_view_equals_rclpy(frame_id, n_intensities):
    from sensor_msgs.msg import LaserScan
    rng = np.random.default_rng(len(frame_id) + n_intensities)
    msg = LaserScan()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_000, 123_456_789
    msg.angle_min, msg.angle_max, msg.angle_increment = -2.35, 2.35, 0.0043
    msg.time_increment, msg.scan_time, msg.range_min, msg.range_max = 1e-5, 0.066, 0.05, 30.0
    ranges = rng.uniform(0.0, 30.0, 1081).astype(np.float32)
    ranges[::7] = np.nan
    ranges[::11] = np.inf
    msg.ranges = ranges.tolist()
    msg.intensities = rng.uniform(0.0, 1.0, n_intensities).astype(np.float32).tolist()
    view = cdr.decode_laserscan(serialize_message(msg))
    back = deserialize_message(serialize_message(msg), LaserScan)
    assert view.header == cdr.Header(cdr.Time(1_700_000_000, 123_456_789), frame_id)
    for name in ('angle_min', 'angle_max', 'angle_increment', 'time_increment', 'scan_time', 'range_min',
                 'range_max'):
        assert getattr(view, name) == getattr(back, name)
    np.testing.assert_array_equal(view.ranges, np.asarray(back.ranges, dtype=np.float32))
    np.testing.assert_array_equal(view.intensities, np.asarray(back.intensities, dtype=np.float32))
    assert not view.ranges.flags.writeable


@pytest.mark.parametrize('frame_id,fmt', [('camera_optical', 'bgr8; jpeg compressed bgr8'), ('', 'png'), ('c', '')])
def test_compressed_image_view_equals_rclpy(frame_id, fmt):
    from sensor_msgs.msg import CompressedImage
    msg = CompressedImage()
    msg.header.frame_id, msg.format = frame_id, fmt
    msg.header.stamp.sec = 17
    msg.data = bytes(range(256)) * 3 + b'\x01'
    view = cdr.decode_compressed_image(serialize_message(msg))
    assert view.header == cdr.Header(cdr.Time(17, 0), frame_id) and view.format == fmt
    assert bytes(view.data) == bytes(msg.data)


@pytest.mark.parametrize('model,n_d', [('plumb_bob', 5), ('', 0), ('rational_polynomial', 8)])
def test_camera_info_view_equals_rclpy(model, n_d):
    from sensor_msgs.msg import CameraInfo
    rng = np.random.default_rng(n_d)
    msg = CameraInfo()
    msg.header.frame_id = 'camera_optical'
    msg.height, msg.width, msg.distortion_model = 480, 640, model
    msg.d = rng.normal(size=n_d).tolist()
    msg.k, msg.r, msg.p = rng.normal(size=9), rng.normal(size=9), rng.normal(size=12)
    msg.binning_x, msg.binning_y = 2, 3
    msg.roi.x_offset, msg.roi.y_offset, msg.roi.height, msg.roi.width, msg.roi.do_rectify = 4, 5, 6, 7, True
    view = cdr.decode_camera_info(serialize_message(msg))
    assert (view.height, view.width, view.distortion_model, view.binning_x, view.binning_y) == (480, 640, model, 2, 3)
    for name in ('d', 'k', 'r', 'p'):
        np.testing.assert_array_equal(getattr(view, name), np.asarray(getattr(msg, name)))
    assert view.roi == cdr.RegionOfInterest(4, 5, 6, 7, True)


def test_truncated_laserscan_raises_cdr_error():
    from sensor_msgs.msg import LaserScan
    msg = LaserScan()
    msg.ranges = [1.0] * 100
    data = serialize_message(msg)
    with pytest.raises(cdr.CdrError):
        cdr.decode_laserscan(data[:-40])


def test_big_endian_scan_and_camera_info_decode():
    from sensor_msgs.msg import CameraInfo, LaserScan
    store = get_typestore(Stores.ROS2_JAZZY)
    scan = LaserScan()
    scan.header.frame_id, scan.angle_min, scan.range_max = 'laser', -1.5, 30.0
    scan.ranges = [1.0, 2.5, float('inf')]
    info = CameraInfo()
    info.header.frame_id, info.width, info.height = 'cam', 320, 240
    info.d = [0.1, -0.2, 0.0, 0.0, 0.01]
    info.k = [300.0, 0.0, 160.0, 0.0, 300.0, 120.0, 0.0, 0.0, 1.0]
    for msg, name, decode in ((scan, 'sensor_msgs/msg/LaserScan', cdr.decode_laserscan),
                              (info, 'sensor_msgs/msg/CameraInfo', cdr.decode_camera_info)):
        little = serialize_message(msg)
        big = bytes(store.serialize_cdr(store.deserialize_cdr(little, name), name, little_endian=False))
        assert big[:2] == b'\x00\x00'
        a, b = decode(little), decode(big)
        for field in a._fields:
            x, y = getattr(a, field), getattr(b, field)
            if isinstance(x, np.ndarray):
                np.testing.assert_array_equal(x, y)
            else:
                assert x == y


@pytest.mark.parametrize('t_ns', [0, 1, 999_999_999, 1_000_000_000, 1_797_881_469_538_342_011])
def test_clock_bytes_are_the_clock_rclpy_reads(t_ns):
    from rosgraph_msgs.msg import Clock
    msg = deserialize_message(cdr.encode_clock(t_ns), Clock)
    assert (msg.clock.sec, msg.clock.nanosec) == divmod(t_ns, 1_000_000_000)
    assert len(cdr.encode_clock(t_ns)) == len(serialize_message(msg))
    with pytest.raises(cdr.CdrError):
        cdr.encode_clock(-1)

