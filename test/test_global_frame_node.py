"""In-process tests of global_frame_node: odom -> map, holding, dropping, jumps, bad input."""
import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import PointCloud2, PointField

from pedsem_ros import topics
from pedsem_ros.conversions.encoding import TRACK_DTYPE, decode_tracks, encode_tracks
from pedsem_ros.conversions.time import to_time_msg
from pedsem_ros.core.geometry import Pose2D
from pedsem_ros.nodes.global_frame import GlobalFrameNode
from pedsem_ros.nodes.qos import SENSOR_QOS, STREAM_QOS
from pedsem_ros.testing import Collector
from test_tracking_nodes import T0, _publish_and_wait, _warm_up_odometry, loc_msg, odom_msg

MAP_FROM_ODOM = Pose2D(10.0, 20.0, 0.5)


def _tracked(t, entries, frame='odom'):
    rows = np.zeros(len(entries), dtype=TRACK_DTYPE)
    for i, (tid, x, y, status) in enumerate(entries):
        rows[i]['track_id'], rows[i]['x'], rows[i]['y'] = tid, x, y
        rows[i]['vx'], rows[i]['hits'], rows[i]['status'] = 1.0, 3 + int(10 * t), status
    return encode_tracks(rows, frame_id=frame, stamp=to_time_msg(t))


def _setup(ros, **overrides):
    from rclpy.parameter import Parameter
    node = ros.add(GlobalFrameNode(context=ros.context,
                                   parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()]))
    helper = ros.node('helper')
    pubs = (helper.create_publisher(Odometry, topics.ODOM, SENSOR_QOS),
            helper.create_publisher(PoseWithCovarianceStamped, topics.LOCALIZATION_POSE, STREAM_QOS),
            helper.create_publisher(PointCloud2, topics.TRACKED, STREAM_QOS))
    out = Collector()
    helper.create_subscription(PointCloud2, topics.TRACKED_MAP, out, STREAM_QOS)
    assert ros.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs))
    _warm_up_odometry(ros, pubs[0], lambda: len(node.core.odometry) > 0)
    return node, pubs, out


def _vehicle_odom(t):
    return Pose2D(1.5 * t, 0.2 * t, 0.05 * t)


def test_tracked_pedestrians_arrive_in_map(ros):
    node, (p_odom, p_loc, p_trk), out = _setup(ros)
    for k in range(25):
        t = T0 + 0.04 * k
        _publish_and_wait(ros, p_odom, odom_msg(t, _vehicle_odom(t - T0)), lambda: node.core.odometry.newest >= t - 1e-6)
        if k % 5 == 0:
            n = node.core.counts['fixes_resolved']
            _publish_and_wait(ros, p_loc, loc_msg(t, MAP_FROM_ODOM @ _vehicle_odom(t - T0)),
                              lambda: node.core.counts['fixes_resolved'] > n)
        if k % 2 == 0:
            n = node.core.counts['released'] + node.core.pending
            _publish_and_wait(ros, p_trk, _tracked(t, [(4, 2.0 + t, 1.0, 1)]),
                              lambda: node.core.counts['released'] + node.core.pending > n)
    assert ros.spin_until(lambda: len(out) >= 10)
    msg = out.messages[0]
    assert msg.header.frame_id == 'map'
    rows = decode_tracks(msg)
    t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    expect = MAP_FROM_ODOM.apply(np.array([[2.0 + t, 1.0]]))[0]
    assert np.hypot(rows['x'][0] - expect[0], rows['y'][0] - expect[1]) < 1e-3
    assert abs(rows['vx'][0] - np.cos(0.5)) < 1e-5 and abs(rows['vy'][0] - np.sin(0.5)) < 1e-5
    assert node.error_counts == {}


def test_missing_localisation_is_held_then_dropped_with_a_counted_reason(ros):
    node, (p_odom, p_loc, p_trk), out = _setup(ros, max_hold_time=0.3)
    for k in range(30):
        t = T0 + 0.04 * k
        _publish_and_wait(ros, p_odom, odom_msg(t, _vehicle_odom(t - T0)), lambda: node.core.odometry.newest >= t - 1e-6)
        if k % 3 == 0:
            n = node.core.pending + node.core.counts['dropped_no_localisation']
            _publish_and_wait(ros, p_trk, _tracked(t, [(1, 0.0, 0.0, 1)]),
                              lambda: node.core.pending + node.core.counts['dropped_no_localisation'] > n)
    assert node.error_counts['no_localisation'] >= 6
    assert node.core.pending <= 3 and len(out) == 0


def test_jump_publishes_a_split_before_the_next_data(ros):
    node, (p_odom, p_loc, p_trk), out = _setup(ros, jump_confirm_time=0.3)
    for k in range(40):
        t = T0 + 0.04 * k
        _publish_and_wait(ros, p_odom, odom_msg(t, _vehicle_odom(t - T0)), lambda: node.core.odometry.newest >= t - 1e-6)
        if k % 5 == 0:
            jump = Pose2D(8.0, 0.0, 0.0) if k >= 20 else Pose2D()
            n = node.core.counts['fixes_resolved']
            _publish_and_wait(ros, p_loc, loc_msg(t, jump @ MAP_FROM_ODOM @ _vehicle_odom(t - T0)),
                              lambda: node.core.counts['fixes_resolved'] > n)
        if k % 2 == 0:
            n = node.core.counts['released'] + node.core.pending
            _publish_and_wait(ros, p_trk, _tracked(t, [(9, 1.0 + t, 0.0, 1)]),
                              lambda: node.core.counts['released'] + node.core.pending > n)
    assert ros.spin_until(lambda: len(out) >= 15)
    statuses = [int(decode_tracks(m)['status'][0]) for m in out.messages]
    assert statuses.count(2) == 1
    i = statuses.index(2)
    before, after = decode_tracks(out.messages[i - 1]), decode_tracks(out.messages[i + 1])
    assert np.hypot(after['x'][0] - before['x'][0], after['y'][0] - before['y'][0]) > 5.0
    assert node.core.counts['jumps'] == 1


def test_bad_input_is_counted_and_logged(ros):
    node, (p_odom, p_loc, p_trk), out = _setup(ros)
    errors = node.error_counts
    _publish_and_wait(ros, p_trk, _tracked(T0, [(1, 0, 0, 1)], frame='base_link'), lambda: errors['wrong_frame'] == 1)
    _publish_and_wait(ros, p_loc, loc_msg(T0, Pose2D(), frame='odom'), lambda: errors['wrong_frame'] == 2)
    bad = PointCloud2()
    bad.header.frame_id = 'odom'
    bad.height, bad.width, bad.point_step, bad.row_step = 1, 1, 4, 4
    bad.fields = [PointField(name='x', offset=0, datatype=PointField.FLOAT32, count=1)]
    bad.data = bytes(4)
    _publish_and_wait(ros, p_trk, bad, lambda: errors['bad_encoding'] == 1)
    _publish_and_wait(ros, p_loc, loc_msg(T0 + 1.0, Pose2D()), lambda: len(node.core._pending_fixes) == 1)
    _publish_and_wait(ros, p_loc, loc_msg(T0 + 0.5, Pose2D()), lambda: errors['localisation_out_of_order'] == 1)
    zero_q = loc_msg(T0 + 2.0, Pose2D())
    zero_q.pose.pose.orientation.w = 0.0
    _publish_and_wait(ros, p_loc, zero_q, lambda: errors['bad_localisation'] == 1)
    _publish_and_wait(ros, p_trk, _tracked(T0 + 1.0, [(1, 0, 0, 1)]), lambda: node.core.pending == 1)
    _publish_and_wait(ros, p_trk, _tracked(T0 + 0.9, [(1, 0, 0, 1)]), lambda: errors['out_of_order'] == 1)
