"""In-process tests of tracker_node, and of the tracker -> global frame -> aggregator chain."""

import numpy as np
import pytest
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import PointCloud2, PointField
from visualization_msgs.msg import MarkerArray

from pedsem_ros import topics
from pedsem_ros.conversions.encoding import DETECTION_DTYPE, decode_completed_tracks, decode_tracks, encode_detections
from pedsem_ros.conversions.time import to_time_msg
from pedsem_ros.core.geometry import Pose2D, yaw_to_quaternion
from pedsem_ros.core.tracks import points_to_tracks
from pedsem_ros.nodes.aggregator import AggregatorNode
from pedsem_ros.nodes.global_frame import GlobalFrameNode
from pedsem_ros.nodes.qos import SENSOR_QOS, STREAM_QOS, TRACKS_QOS
from pedsem_ros.nodes.tracker import TrackerNode
from pedsem_ros.testing import Collector


def odom_msg(t, pose, frame='odom', child='base_link'):
    m = Odometry()
    m.header.frame_id, m.child_frame_id = frame, child
    m.header.stamp = to_time_msg(t)
    m.pose.pose.position.x, m.pose.pose.position.y = pose.x, pose.y
    q = yaw_to_quaternion(pose.yaw)
    m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z, m.pose.pose.orientation.w = \
        (float(v) for v in q)
    return m


def loc_msg(t, pose, frame='map'):
    m = PoseWithCovarianceStamped()
    m.header.frame_id = frame
    m.header.stamp = to_time_msg(t)
    m.pose.pose.position.x, m.pose.pose.position.y = pose.x, pose.y
    q = yaw_to_quaternion(pose.yaw)
    m.pose.pose.orientation.z, m.pose.pose.orientation.w = float(q[2]), float(q[3])
    return m


def det_msg(t, xy_base, frame='base_link'):
    arr = np.zeros(len(xy_base), dtype=DETECTION_DTYPE)
    if len(xy_base):
        arr['x'], arr['y'] = np.asarray(xy_base)[:, 0], np.asarray(xy_base)[:, 1]
    arr['score'] = arr['confidence'] = 0.9
    arr['n_layers'], arr['camera'] = 1, -1
    return encode_detections(arr, frame_id=frame, stamp=to_time_msg(t))


class Scene:
    """Vehicle driving a curve in odom (which is offset from map); two walkers in map."""

    map_from_odom = Pose2D(30.0, -10.0, 0.6)

    @staticmethod
    def vehicle_odom(t):
        return Pose2D(2.0 * t, 0.1 * t * t, 0.1 * t)

    def vehicle_map(self, t):
        return self.map_from_odom @ self.vehicle_odom(t)

    def walkers_map(self, t):
        a = self.map_from_odom.apply(np.array([[8.0 + 1.1 * t, 3.0 - 0.2 * t]]))[0]
        b = self.map_from_odom.apply(np.array([[20.0 - 0.9 * t, -4.0 + 0.5 * t]]))[0]
        return np.vstack([a, b]), np.array([1.1, -0.9])

    def walkers_base(self, t):
        xy, _ = self.walkers_map(t)
        return self.vehicle_map(t).inverse().apply(xy)


def _publish_and_wait(ros, pub, msg, condition, timeout=2.0):
    pub.publish(msg)
    assert ros.spin_until(condition, timeout=timeout), 'message was not processed'


def _warm_up_odometry(ros, pub, condition, timeout=5.0):
    """Best-effort odometry can be lost until discovery completes on both sides: publish odometry
    at stamps 0.000, 0.001, ... (before the scene starts at T0) until ``condition`` holds."""
    k = 0
    while not condition():
        assert k < timeout / 0.02, 'odometry never arrived'
        pub.publish(odom_msg(0.001 * k, Scene.vehicle_odom(0.0)))
        ros.spin_for(0.02)
        k += 1


T0 = 1.0
#: These tests feed one detection source: no reorder window (each message is fused on arrival).
ONE_SENSOR = Parameter('reorder_window', value=0.0)


def test_tracker_node_tracks_in_odom_with_ego_motion(ros):
    tracker = ros.add(TrackerNode(context=ros.context, parameter_overrides=[ONE_SENSOR]))
    helper = ros.node('helper')
    pub_odom = helper.create_publisher(Odometry, topics.ODOM, SENSOR_QOS)
    pub_det = helper.create_publisher(PointCloud2, topics.DETECTIONS, STREAM_QOS)
    tracked, marks = Collector(), Collector()
    helper.create_subscription(PointCloud2, topics.TRACKED, tracked, STREAM_QOS)
    helper.create_subscription(MarkerArray, topics.TRACK_MARKERS, marks, STREAM_QOS)
    assert ros.spin_until(lambda: pub_det.get_subscription_count() > 0 and pub_odom.get_subscription_count() > 0)
    scene = Scene()
    _warm_up_odometry(ros, pub_odom, lambda: len(tracker.odometry) > 0)
    for k in range(40):
        t = 0.08 * k
        for j in range(4):
            to = t + 0.02 * j
            _publish_and_wait(ros, pub_odom, odom_msg(T0 + to, scene.vehicle_odom(to)),
                              lambda: tracker.odometry.newest >= T0 + to - 1e-9)
        n = tracker.processed
        _publish_and_wait(ros, pub_det, det_msg(T0 + t, scene.walkers_base(t)), lambda: tracker.processed > n)
    assert ros.spin_until(lambda: len(tracked) >= 40 and len(marks) >= 40)
    last = decode_tracks(tracked.last)
    assert tracked.last.header.frame_id == 'odom'
    assert len(last) == 2 and (last['status'] == 1).all()
    t = 0.08 * 39
    truth_odom = np.array([[8.0 + 1.1 * t, 3.0 - 0.2 * t], [20.0 - 0.9 * t, -4.0 + 0.5 * t]])
    order = np.argsort(last['x'])
    np.testing.assert_allclose(np.column_stack([last['x'], last['y']])[order], truth_odom, atol=0.05)
    np.testing.assert_allclose(last['vx'][order], [1.1, -0.9], atol=0.1)
    assert tracker.error_counts == {}
    assert any(m.ns == 'velocity' for m in marks.last.markers)


def test_tracks_do_not_depend_on_whether_detections_or_odometry_arrive_first(ros):
    """Detections wait for odometry at or after their stamp (interpolated, never extrapolated):
    the same stream gives the same tracks however the two topics interleave."""
    scene = Scene()
    outputs = []
    for detections_first in (False, True):
        tracker = TrackerNode(context=ros.context, parameter_overrides=[Parameter('publish_markers', value=False), ONE_SENSOR])
        sent = []
        tracker.pub_tracks.publish = sent.append
        tracker._on_odometry(odom_msg(T0 - 0.02, scene.vehicle_odom(-0.02)))
        for k in range(30):
            t = 0.08 * k
            detections = det_msg(T0 + t, scene.walkers_base(t))
            odometry = [odom_msg(T0 + t + 0.02 * j, scene.vehicle_odom(t + 0.02 * j)) for j in range(4)]
            if detections_first:   # odometry reaches only t - 0.02: held until the next odometry
                tracker._on_detections(detections)
                assert len(sent) == k
            for j, msg in enumerate(odometry):
                tracker._on_odometry(msg)
                if j == 0 and not detections_first:
                    tracker._on_detections(detections)
        assert tracker.error_counts == {}
        outputs.append([bytes(m) for m in sent])
        tracker.destroy_node()
    assert len(outputs[0]) == 30 and outputs[0] == outputs[1]


def _bad_cloud(frame='base_link'):
    msg = PointCloud2()
    msg.header.frame_id = frame
    msg.height, msg.width = 1, 1
    msg.fields = [PointField(name='x', offset=0, datatype=PointField.FLOAT32, count=1)]
    msg.point_step, msg.row_step = 4, 4
    msg.data = bytes(4)
    return msg


def test_tracker_node_counts_bad_input_and_keeps_going(ros):
    tracker = ros.add(TrackerNode(context=ros.context, parameter_overrides=[ONE_SENSOR]))
    helper = ros.node('helper')
    pub_odom = helper.create_publisher(Odometry, topics.ODOM, SENSOR_QOS)
    pub_det = helper.create_publisher(PointCloud2, topics.DETECTIONS, STREAM_QOS)
    assert ros.spin_until(lambda: pub_det.get_subscription_count() > 0 and pub_odom.get_subscription_count() > 0)
    _warm_up_odometry(ros, pub_odom, lambda: len(tracker.odometry) > 0)
    for k in range(11):
        t = T0 + 0.1 * k
        _publish_and_wait(ros, pub_odom, odom_msg(t, Pose2D(0.1 * k, 0, 0)), lambda: tracker.odometry.newest >= t - 1e-6)
    errors = tracker.error_counts
    _publish_and_wait(ros, pub_det, det_msg(T0 + 0.5, [[3.0, 0.0]], frame='laser'), lambda: errors['wrong_frame'] == 1)
    _publish_and_wait(ros, pub_det, _bad_cloud(), lambda: errors['bad_encoding'] == 1)
    _publish_and_wait(ros, pub_odom, odom_msg(T0 + 1.1, Pose2D(), frame='map'), lambda: errors['wrong_frame'] == 2)
    bad_q = odom_msg(T0 + 1.1, Pose2D())
    bad_q.pose.pose.orientation.w = 0.0
    _publish_and_wait(ros, pub_odom, bad_q, lambda: errors['bad_odometry'] == 1)
    _publish_and_wait(ros, pub_odom, odom_msg(T0 + 0.3, Pose2D()), lambda: errors['odometry_out_of_order'] == 1)
    _publish_and_wait(ros, pub_det, det_msg(T0 + 0.6, [[3.0, 0.0]]), lambda: tracker.processed == 1)
    _publish_and_wait(ros, pub_det, det_msg(T0 + 0.4, [[3.0, 0.0]]), lambda: errors['out_of_order'] == 1)
    nan_det = det_msg(T0 + 0.7, [[np.nan, 0.0]])
    _publish_and_wait(ros, pub_det, nan_det, lambda: errors['bad_detections'] == 1)
    # detections beyond the odometry wait for it, and are processed when it arrives
    _publish_and_wait(ros, pub_det, det_msg(T0 + 1.15, [[3.0, 0.0]]), lambda: len(tracker._held) == 1)
    _publish_and_wait(ros, pub_odom, odom_msg(T0 + 1.2, Pose2D(0.12, 0, 0)), lambda: tracker.processed == 2)
    # run-time parameter change reaches the core
    assert tracker.set_parameters([Parameter('max_coast_time', value=2.5)])[0].successful
    assert tracker.tracker.max_coast_time == 2.5
    assert not tracker.set_parameters([Parameter('gate_probability', value=1.0)])[0].successful


def test_tracker_global_frame_aggregator_chain(ros, tmp_path):
    """Detections -> tracker -> global frame -> aggregator: completed tracks in map match the walkers."""
    store = tmp_path / 'tracks.sqlite'
    tracker = ros.add(TrackerNode(context=ros.context, parameter_overrides=[ONE_SENSOR]))
    gf = ros.add(GlobalFrameNode(context=ros.context))
    agg = ros.add(AggregatorNode(context=ros.context, parameter_overrides=[
        Parameter('store_path', value=str(store)), Parameter('min_points', value=10)]))
    helper = ros.node('helper')
    pub_odom = helper.create_publisher(Odometry, topics.ODOM, SENSOR_QOS)
    pub_loc = helper.create_publisher(PoseWithCovarianceStamped, topics.LOCALIZATION_POSE, STREAM_QOS)
    pub_det = helper.create_publisher(PointCloud2, topics.DETECTIONS, STREAM_QOS)
    completed = Collector()
    helper.create_subscription(PointCloud2, topics.COMPLETED_TRACKS, completed, TRACKS_QOS)
    assert ros.spin_until(lambda: pub_det.get_subscription_count() > 0 and pub_odom.get_subscription_count() > 1
                          and pub_loc.get_subscription_count() > 0)
    scene = Scene()
    _warm_up_odometry(ros, pub_odom, lambda: len(tracker.odometry) > 0 and len(gf.core.odometry) > 0)
    n_steps = 70
    for k in range(n_steps):
        t = 0.08 * k
        for j in range(4):
            to = t + 0.02 * j
            _publish_and_wait(ros, pub_odom, odom_msg(T0 + to, scene.vehicle_odom(to)),
                              lambda: gf.core.odometry.newest >= T0 + to - 1e-9
                              and tracker.odometry.newest >= T0 + to - 1e-9)
        if k % 2 == 0:
            n_fix = gf.core.counts['fixes_resolved'] + len(gf.core._pending_fixes)
            _publish_and_wait(ros, pub_loc, loc_msg(T0 + t, scene.vehicle_map(t)),
                              lambda: gf.core.counts['fixes_resolved'] + len(gf.core._pending_fixes) > n_fix)
        n = gf.core.counts['released'] + gf.core.pending
        # the walkers leave the sensor's view after 3 s
        xy = scene.walkers_base(t) if t < 3.0 else np.zeros((0, 2))
        _publish_and_wait(ros, pub_det, det_msg(T0 + t, xy),
                          lambda: gf.core.counts['released'] + gf.core.pending > n)
    assert ros.spin_until(lambda: len(completed) >= 2, timeout=5.0)
    tracks = [tr for msg in completed.messages for tr in points_to_tracks(decode_completed_tracks(msg))]
    assert sorted(tr.track_id for tr in tracks) == [1, 2]
    for tr in tracks:
        truth = np.array([scene.walkers_map(t - T0)[0] for t in tr.t])
        err = np.hypot(*(tr.xy[:, None, :] - truth).transpose(2, 0, 1))
        assert err.min(axis=1).max() < 0.1                 # positions in map within 10 cm
        assert np.median(tr.speed) == pytest.approx(1.12 if tr.xy[0, 0] < 45 else 1.03, abs=0.15)
        assert 2.5 < tr.duration < 3.1 and tr.t[0] < T0 + 0.3
    assert tracker.error_counts == {} and gf.error_counts == {} and agg.error_counts == {}
    assert len(agg.store) == 2


def test_ros1_frame_names_are_the_same_frames(ros):
    """A ROS 1 bag names its frames '/odom' and '/base_link': they are odom and base_link."""
    from pedsem_ros.conversions.time import same_frame
    assert same_frame('/base_link', 'base_link') and same_frame('odom', '/odom')
    assert not same_frame('/base_footprint', 'base_link')
    tracker = TrackerNode(context=ros.context, parameter_overrides=[Parameter('publish_markers', value=False), ONE_SENSOR])
    sent = []
    tracker.pub_tracks.publish = sent.append
    for k in range(3):
        tracker._on_odometry(odom_msg(T0 + 0.1 * k, Scene.vehicle_odom(0.1 * k), frame='/odom', child='/base_link'))
    tracker._on_detections(det_msg(T0 + 0.05, [[3.0, 1.0]], frame='/base_link'))
    assert tracker.error_counts == {} and tracker.processed == 1 and len(sent) == 1
    tracker.destroy_node()


def _two_sensor_stream(scene, seconds=6.0):
    """Detections of a 20 Hz laser (stamped when they arrive) and a 10 Hz LIDAR (stamped at the
    start of its revolution, arriving 0.15 s later: one period plus detection), in arrival order,
    with 50 Hz odometry; ``[(kind, msg)]``."""
    events = []
    for k in range(int(seconds * 50)):
        t = 0.02 * k
        events.append((t, 0, 'odom', odom_msg(T0 + t, scene.vehicle_odom(t))))
    for k in range(int(seconds * 20)):
        t = 0.05 * k + 0.001
        events.append((t, 1, 'det', det_msg(T0 + t, scene.walkers_base(t))))
    for k in range(int(seconds * 10) - 2):
        t = 0.1 * k + 0.03
        events.append((t + 0.15, 2, 'det', det_msg(T0 + t, scene.walkers_base(t))))
    events.sort(key=lambda e: (e[0], e[1]))
    return [(kind, msg) for _, _, kind, msg in events]


@pytest.mark.parametrize('window', [0.2, 0.0])
def test_laser_and_lidar_detections_are_fused_in_stamp_order(ros, window):
    """The LIDAR's detections arrive after laser detections stamped later: within the reorder
    window they are all fused, in stamp order; without it about one LIDAR message in two is
    dropped as out of order."""
    scene = Scene()
    tracker = TrackerNode(context=ros.context, parameter_overrides=[
        Parameter('publish_markers', value=False), Parameter('reorder_window', value=window)])
    sent = []
    tracker.pub_tracks.publish = sent.append
    stream = _two_sensor_stream(scene)
    n_detections = sum(kind == 'det' for kind, _ in stream)
    for kind, msg in stream:
        (tracker._on_odometry if kind == 'odom' else tracker._on_detections)(msg)
    tracker.flush()
    stamps = [decode_tracks_stamp(m) for m in sent]
    assert stamps == sorted(stamps)
    if window > 0:
        assert tracker.error_counts == {}
        assert tracker.processed == len(sent) == n_detections
    else:
        assert tracker.error_counts.get('out_of_order', 0) >= 20
        assert tracker.processed == n_detections - tracker.error_counts['out_of_order']
    tracker.destroy_node()


def decode_tracks_stamp(serialized) -> float:
    """Header stamp (s) of a serialized tracked-pedestrians message."""
    from rclpy.serialization import deserialize_message
    msg = serialized if isinstance(serialized, PointCloud2) else deserialize_message(bytes(serialized), PointCloud2)
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
