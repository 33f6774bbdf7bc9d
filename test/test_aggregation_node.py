"""In-process tests of aggregator_node: store before publish, republish to late joiners, bad input."""
import numpy as np
from rclpy.parameter import Parameter
from sensor_msgs.msg import PointCloud2, PointField

from pedsem_ros import topics
from pedsem_ros.conversions.encoding import TRACK_DTYPE, decode_completed_tracks, encode_tracks
from pedsem_ros.conversions.time import to_time_msg
from pedsem_ros.core.tracks import points_to_tracks
from pedsem_ros.nodes.aggregator import AggregatorNode, default_store_path
from pedsem_ros.nodes.qos import STREAM_QOS, TRACKS_QOS
from pedsem_ros.perception.track_store import TrackStore
from pedsem_ros.testing import Collector


def _msg(t, entries, frame='map'):
    rows = np.zeros(len(entries), dtype=TRACK_DTYPE)
    for i, (tid, x, y, hits, status) in enumerate(entries):
        rows[i]['track_id'], rows[i]['x'], rows[i]['y'] = tid, x, y
        rows[i]['vx'], rows[i]['hits'], rows[i]['status'] = 1.25, hits, status
    return encode_tracks(rows, frame_id=frame, stamp=to_time_msg(t))


def _node(ros, store, **overrides):
    params = [Parameter('store_path', value=str(store))] + [Parameter(k, value=v) for k, v in overrides.items()]
    return ros.add(AggregatorNode(context=ros.context, parameter_overrides=params))


def _send_walk(ros, node, pub, tid, t0, n=10, end=True):
    for k in range(n):
        pub.publish(_msg(t0 + 0.1 * k, [(tid, 0.125 * k, float(tid), k + 1, 1)]))
        assert ros.spin_until(lambda: node.core.last_stamp_ is not None and node.core.last_stamp_ >= t0 + 0.1 * k - 1e-6)
    if end:
        pub.publish(_msg(t0 + 0.1 * n, [(tid, 0.0, 0.0, n, 2)]))


def _ids(collector):
    return sorted({tr.track_id for m in collector.messages for tr in points_to_tracks(decode_completed_tracks(m))})


def test_completed_track_is_stored_then_published_with_a_durable_id(ros, tmp_path):
    store = tmp_path / 'tracks.sqlite'
    node = _node(ros, store)
    helper = ros.node('helper')
    pub = helper.create_publisher(PointCloud2, topics.TRACKED_MAP, STREAM_QOS)
    out = Collector()
    helper.create_subscription(PointCloud2, topics.COMPLETED_TRACKS, out, TRACKS_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    _send_walk(ros, node, pub, tid=42, t0=1.0)
    assert ros.spin_until(lambda: len(out) >= 1)
    msg = out.last
    assert msg.header.frame_id == 'map'
    (track,) = points_to_tracks(decode_completed_tracks(msg))
    assert track.track_id == 1 and len(track) == 10
    np.testing.assert_allclose(track.speed, 1.25, atol=1e-6)
    with TrackStore(store) as s:               # a second connection sees the committed track (WAL)
        assert s.ids() == [1] and len(s.get(1)) == 10
    # an ended tracker id can reappear (new person, same id after a split): it becomes a new track
    _send_walk(ros, node, pub, tid=42, t0=3.0)
    assert ros.spin_until(lambda: _ids(out) == [1, 2])
    assert node.stored == 2 and node.error_counts == {}


def test_restart_republishes_the_store_to_a_late_joiner(ros, tmp_path):
    store = tmp_path / 'tracks.sqlite'
    first = _node(ros, store, republish_on_start=False, republish_on_new_subscriber=False)
    helper = ros.node('helper')
    pub = helper.create_publisher(PointCloud2, topics.TRACKED_MAP, STREAM_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    for i in range(5):
        _send_walk(ros, first, pub, tid=i + 1, t0=1.0 + 2.0 * i)
    assert ros.spin_until(lambda: first.stored == 5)
    # open track at "crash" time: not durable, by design
    _send_walk(ros, first, pub, tid=77, t0=20.0, end=False)
    ros.executor.remove_node(first)
    first.destroy_node()
    second = _node(ros, store, republish_batch_size=2)
    assert ros.spin_until(lambda: not second.republishing)   # republished on start, before anyone listens
    late = Collector()
    helper.create_subscription(PointCloud2, topics.COMPLETED_TRACKS, late, TRACKS_QOS)
    assert ros.spin_until(lambda: _ids(late) == [1, 2, 3, 4, 5] and not second.republishing, timeout=5.0)
    # the batches hold whole tracks, at most 2 per message
    assert max(len({int(i) for i in decode_completed_tracks(m)['track_id']}) for m in late.messages) == 2
    assert len(second.store) == 5


def test_graceful_shutdown_flushes_open_tracks(ros, tmp_path):
    store = tmp_path / 'tracks.sqlite'
    node = _node(ros, store)
    helper = ros.node('helper')
    pub = helper.create_publisher(PointCloud2, topics.TRACKED_MAP, STREAM_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    _send_walk(ros, node, pub, tid=5, t0=1.0, end=False)
    assert node.core.open_track_ids == [5]
    node.on_shutdown()
    with TrackStore(store) as s:
        assert len(s) == 1


def test_bad_input_is_counted(ros, tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_HOME', str(tmp_path / 'ros_home'))
    assert default_store_path() == tmp_path / 'ros_home' / 'pedsem_ros' / 'completed_tracks.sqlite'
    node = ros.add(AggregatorNode(context=ros.context))
    assert default_store_path().exists()
    helper = ros.node('helper')
    pub = helper.create_publisher(PointCloud2, topics.TRACKED_MAP, STREAM_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    errors = node.error_counts
    pub.publish(_msg(1.0, [(1, 0, 0, 1, 1)], frame='odom'))
    assert ros.spin_until(lambda: errors['wrong_frame'] == 1)
    bad = PointCloud2()
    bad.header.frame_id = 'map'
    bad.height, bad.width, bad.point_step, bad.row_step = 1, 1, 4, 4
    bad.fields = [PointField(name='x', offset=0, datatype=PointField.FLOAT32, count=1)]
    bad.data = bytes(4)
    pub.publish(bad)
    assert ros.spin_until(lambda: errors['bad_encoding'] == 1)
    pub.publish(_msg(2.0, [(1, 0, 0, 1, 1)]))
    pub.publish(_msg(1.5, [(1, 0, 0, 2, 1)]))
    assert ros.spin_until(lambda: errors['out_of_order'] == 1)
    pub.publish(_msg(2.5, [(1, np.nan, 0, 3, 1)]))
    assert ros.spin_until(lambda: errors['non_finite_rows'] == 1)
    assert not node.set_parameters([Parameter('min_points', value=0)])[0].successful
    assert node.set_parameters([Parameter('timeout', value=9.0)])[0].successful and node.core.timeout == 9.0
