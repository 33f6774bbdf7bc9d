"""detector_node end to end over ROS: detections out, bad input logged and counted, never a crash."""
from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, LaserScan, PointCloud2

from pedsem_ros import topics
from pedsem_ros.conversions.encoding import decode_detections
from pedsem_ros.conversions.image import array_to_compressed, array_to_image
from pedsem_ros.conversions.pointcloud import array_to_pointcloud2
from pedsem_ros.conversions.time import to_time_msg
from pedsem_ros.nodes.detector import DetectorNode
from pedsem_ros.nodes.qos import STREAM_QOS
from pedsem_ros.testing import Collector
from test_detection_detector import ANGLE_MIN, INC, N_BEAMS, lidar_body_cloud, person_scan

FX = 160.0 / math.tan(math.radians(30.0))


def scan_msg(ranges: np.ndarray, stamp: float, frame: str = 'laser') -> LaserScan:
    msg = LaserScan()
    msg.header.frame_id = frame
    msg.header.stamp = to_time_msg(stamp)
    msg.angle_min = ANGLE_MIN
    msg.angle_increment = INC
    msg.angle_max = ANGLE_MIN + INC * (len(ranges) - 1)
    msg.range_min = 0.05
    msg.range_max = 30.0
    msg.ranges = [float(r) for r in ranges]
    return msg


def info_msg(stamp: float, frame: str = 'camera_optical', k=None) -> CameraInfo:
    msg = CameraInfo()
    msg.header.frame_id = frame
    msg.header.stamp = to_time_msg(stamp)
    msg.width, msg.height = 320, 240
    msg.k = k if k is not None else [FX, 0.0, 159.5, 0.0, FX, 119.5, 0.0, 0.0, 1.0]
    msg.distortion_model = 'plumb_bob'
    msg.d = [0.0] * 5
    return msg


class Harness:
    def __init__(self, ros, **params):
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.node = DetectorNode(context=ros.context, parameter_overrides=overrides)
        ros.add(self.node)
        self.ros = ros
        helper = ros.node('detector_test_io')
        self.out = Collector()
        helper.create_subscription(PointCloud2, topics.DETECTIONS, self.out, STREAM_QOS)
        self.pub = {
            'scan': helper.create_publisher(LaserScan, topics.SCAN, STREAM_QOS),
            'points': helper.create_publisher(PointCloud2, topics.LIDAR_POINTS, STREAM_QOS),
            'info': helper.create_publisher(CameraInfo, topics.CAMERA_INFO, STREAM_QOS),
            'image': helper.create_publisher(Image, topics.CAMERA_IMAGE, STREAM_QOS),
            'compressed': helper.create_publisher(CompressedImage, topics.CAMERA_IMAGE_COMPRESSED, STREAM_QOS),
        }
        assert ros.spin_until(lambda: all(p.get_subscription_count() > 0 for k, p in self.pub.items()
                                          if self._subscribed(k)), 5.0)
        assert ros.spin_until(lambda: self.node.pub_detections.get_subscription_count() > 0, 5.0)

    def _subscribed(self, key: str) -> bool:
        p = self.node.params
        return {'scan': p.use_laser_scan, 'points': p.use_point_cloud}.get(key, p.use_camera)

    def settle(self) -> None:
        """Wait until the helper process (worker_process) has handled every message sent."""
        if self.node.uses_worker:
            assert self.node._worker.wait_idle(5.0)

    def send(self, key: str, msg) -> None:
        topic = self.pub[key].topic_name
        before = self.node.input_counts[topic]
        self.pub[key].publish(msg)
        assert self.ros.spin_until(lambda: self.node.input_counts[topic] > before, 5.0)


@pytest.fixture
def rng():
    return np.random.default_rng(7)


@pytest.fixture(params=[False, True], ids=['in_process', 'helper_process'])
def worker(request):
    """The detection engine in this process, or in a helper process (``worker_process``)."""
    return request.param


def test_scan_in_detections_out(ros, rng, worker):
    h = Harness(ros, worker_process=worker, use_point_cloud=False, use_camera=False)
    h.send('scan', scan_msg(person_scan(np.array([[2.5, 0.0]]), rng), 100.0))
    assert ros.spin_until(lambda: len(h.out.messages) == 1, 5.0)
    msg = h.out.messages[0]
    assert msg.header.frame_id == 'base_link'
    assert msg.header.stamp.sec == 100
    det = decode_detections(msg)
    best = det[np.argmax(det['confidence'])]
    # laser at x = 1.9 m in base_link: the person 2.5 m ahead of it is at x = 4.4 m
    assert best['x'] == pytest.approx(4.4, abs=0.15) and best['y'] == pytest.approx(0.0, abs=0.15)
    assert best['confidence'] >= 0.5 and best['camera'] == -1 and best['n_layers'] == 1
    assert np.all(det['confidence'] >= h.node.params.min_confidence)


def test_bad_scans_are_counted_not_fatal(ros, rng, worker):
    h = Harness(ros, worker_process=worker, use_point_cloud=False, use_camera=False)
    good = person_scan(np.array([[2.0, 0.5]]), rng)
    h.send('scan', scan_msg(np.full(N_BEAMS, np.nan), 1.0))           # all NaN: counted, published empty
    h.send('scan', scan_msg(np.full(N_BEAMS, np.inf), 2.0))           # all inf: counted, published empty
    h.send('scan', scan_msg(np.zeros(0), 3.0))                        # empty scan: rejected
    bad = scan_msg(good, 4.0)
    bad.angle_increment = 0.0
    h.send('scan', bad)                                               # bad geometry
    short = scan_msg(good[:100], 4.5)
    short.angle_max = ANGLE_MIN + INC * (N_BEAMS - 1)
    h.send('scan', short)                                             # ranges do not fill the angles
    h.send('scan', scan_msg(good, 5.0, frame='base_laser'))           # wrong frame
    h.send('scan', scan_msg(good, 6.0))
    h.send('scan', scan_msg(good, 5.5))                               # out of order
    mixed = good.copy()
    mixed[::3] = np.nan
    mixed[1::7] = 0.0
    mixed[2::11] = 30.0
    h.send('scan', scan_msg(mixed, 7.0))                              # some bad returns: fine
    assert ros.spin_until(lambda: len(h.out.messages) == 4, 5.0)
    assert dict(h.node.error_counts) == {'no_valid_returns': 2, 'empty_scan': 1, 'bad_scan': 2, 'wrong_frame': 1,
                                         'out_of_order': 1}
    sizes = [len(decode_detections(m)) for m in h.out.messages]
    assert sizes[:2] == [0, 0] and sizes[2] >= 1 and sizes[3] >= 1


def test_point_cloud_input_and_bad_clouds(ros, rng, worker):
    h = Harness(ros, worker_process=worker, use_laser_scan=False, use_camera=False)
    xyz, ring = lidar_body_cloud(rng, np.array([[8.0, 0.0]]))
    cloud = np.zeros(len(xyz), dtype=[('x', '<f4'), ('y', '<f4'), ('z', '<f4'), ('intensity', '<f4'),
                                      ('ring', '<u2')])
    cloud['x'], cloud['y'], cloud['z'], cloud['ring'] = xyz[:, 0], xyz[:, 1], xyz[:, 2], ring
    h.send('points', array_to_pointcloud2(cloud, 'lidar', to_time_msg(10.0)))
    no_ring = np.zeros(3, dtype=[('x', '<f4'), ('y', '<f4'), ('z', '<f4')])
    h.send('points', array_to_pointcloud2(no_ring, 'lidar', to_time_msg(11.0)))   # bad encoding
    nan_cloud = cloud.copy()
    nan_cloud['x'][::2] = np.nan
    h.send('points', array_to_pointcloud2(nan_cloud, 'lidar', to_time_msg(12.0)))
    h.send('points', array_to_pointcloud2(cloud[:0], 'lidar', to_time_msg(13.0)))  # empty cloud
    h.send('points', array_to_pointcloud2(cloud, 'laser', to_time_msg(14.0)))      # wrong frame
    all_nan = cloud.copy()
    all_nan['z'] = np.nan
    h.send('points', array_to_pointcloud2(all_nan, 'lidar', to_time_msg(15.0)))    # counted, published empty
    assert ros.spin_until(lambda: len(h.out.messages) == 4, 5.0)
    assert dict(h.node.error_counts) == {'bad_encoding': 1, 'wrong_frame': 1, 'no_valid_returns': 1}
    assert len(decode_detections(h.out.messages[3])) == 0
    first = decode_detections(h.out.messages[0])
    best = first[np.argmax(first['confidence'])]
    assert best['x'] == pytest.approx(9.95, abs=0.3) and best['n_layers'] == 4 and best['confidence'] > 0.5
    assert len(decode_detections(h.out.messages[2])) == 0


def test_camera_images_bad_images_and_laser_only_fallback(ros, rng, worker):
    h = Harness(ros, worker_process=worker, use_point_cloud=False, use_camera=True)
    scan = person_scan(np.array([[2.0, 0.0]]), rng)
    # before any CameraInfo: laser-only, published at once
    h.send('scan', scan_msg(scan, 1.0))
    assert ros.spin_until(lambda: len(h.out.messages) == 1, 5.0)
    h.send('info', info_msg(1.0, frame='camera'))                     # wrong frame
    h.send('info', info_msg(1.0, k=[0.0] * 9))                        # bad intrinsics
    h.send('info', info_msg(1.0))
    grey = np.full((240, 320, 3), 90, dtype=np.uint8)
    h.send('image', array_to_image(grey, 'bgr8', 'camera_optical', to_time_msg(1.95)))
    h.send('scan', scan_msg(scan, 2.0))                               # waits for the next image
    h.send('image', array_to_image(np.zeros((100, 100, 3), np.uint8), 'bgr8', 'camera_optical',
                                   to_time_msg(2.01)))                # wrong size
    h.send('image', array_to_image(np.zeros((240, 320), np.float32), '32FC1', 'camera_optical',
                                   to_time_msg(2.02)))                # wrong encoding
    broken = CompressedImage()
    broken.header.frame_id = 'camera_optical'
    broken.header.stamp = to_time_msg(2.03)
    broken.format = 'jpeg'
    broken.data = b'not a jpeg'
    h.send('compressed', broken)                                       # undecodable
    h.send('compressed', array_to_compressed(grey, 'bgr8', 'jpeg', frame_id='camera_optical',
                                             stamp=to_time_msg(2.04)))
    assert ros.spin_until(lambda: len(h.out.messages) == 2, 5.0)
    det = decode_detections(h.out.messages[1])
    assert np.any(det['camera'] == 0)  # a grey image rejects the person: a verdict was made
    h.send('image', array_to_image(grey[:, :, 0], 'mono8', 'camera_optical', to_time_msg(2.0)))  # out of order
    h.settle()
    assert h.node.error_counts == {'wrong_frame': 1, 'bad_camera_info': 1, 'bad_image': 3, 'out_of_order': 1}
    # the camera stops: after camera_timeout the scans pass at once without a verdict
    h.send('scan', scan_msg(scan, 10.0))
    assert ros.spin_until(lambda: len(h.out.messages) == 3, 5.0)
    assert np.all(decode_detections(h.out.messages[2])['camera'] == -1)


def test_parameters_are_validated_and_applied(ros, rng, worker):
    h = Harness(ros, worker_process=worker, use_point_cloud=False, use_camera=False)
    node = h.node
    bad = node.set_parameters([Parameter('max_leg_separation', value=-1.0)])
    assert not bad[0].successful
    bad = node.set_parameters([Parameter('laser_pose', value=[0.0, 0.0, 0.0])])
    assert not bad[0].successful
    bad = node.set_parameters([Parameter('leg_model_path', value='/no/such/model.json')])
    assert not bad[0].successful
    ok = node.set_parameters([Parameter('min_confidence', value=0.99), Parameter('single_leg_weight', value=0.0)])
    assert all(r.successful for r in ok)
    assert node.engine.min_confidence == 0.99
    assert node.engine.laser.params.single_leg_weight == 0.0
    ok = node.set_parameters([Parameter('laser_min_range', value=0.5), Parameter('laser_max_range', value=8.0)])
    assert all(r.successful for r in ok)
    assert node.engine.laser.params.min_range == 0.5 and node.engine.laser.params.max_range == 8.0
    bad = node.set_parameters([Parameter('laser_min_range', value=9.0)])
    assert not bad[0].successful and 'laser_max_range' in bad[0].reason
    assert node.set_parameters([Parameter('lidar_max_range', value=3.0)])[0].successful
    bad = node.set_parameters([Parameter('lidar_min_range', value=5.0)])
    assert not bad[0].successful and 'lidar_max_range' in bad[0].reason
    assert node.params.lidar_max_range == 3.0 and node.params.lidar_min_range == 0.0
