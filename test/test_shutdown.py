"""A shutdown that loses nothing: the perception graph stopped in the middle of the demo drive,
with detections in the detector's helper, detections held by the tracker, messages held by the
global frame and open tracks in the aggregator, flushes every stage into the track store."""
from __future__ import annotations

from pathlib import Path

import pytest
import rclpy

from pedsem_ros import topics
from pedsem_ros.bag import BagReader, message_class
from pedsem_ros.nodes.aggregator import AggregatorNode
from pedsem_ros.nodes.compose import NodeGraph
from pedsem_ros.nodes.detector import DetectorNode
from pedsem_ros.nodes.global_frame import GlobalFrameNode
from pedsem_ros.nodes.qos import SENSOR_QOS, STREAM_QOS
from pedsem_ros.nodes.tracker import TrackerNode
from pedsem_ros.perception.track_store import TrackStore

DEMO_BAG = Path(__file__).resolve().parents[1] / 'bags' / 'demo_campus' / 'bag'
#: Seconds of the drive played before the stop: people are in view and tracked then.
CUT_S = 40.0


def _stream(seconds: float, localisation_gap: float) -> list[tuple[str, bytes]]:
    """The drive's first ``seconds``, ending with a scan, without the last ``localisation_gap``
    seconds of localisation (a drop-out: the global frame holds what the tracker sends)."""
    wanted = {topics.SCAN, topics.ODOM, topics.LOCALIZATION_POSE}
    out = []
    with BagReader(DEMO_BAG) as bag:
        start = None
        for message in bag.messages(topics=wanted, raw=True):
            start = message.t_ns if start is None else start
            t = (message.t_ns - start) * 1e-9
            if t > seconds:
                break
            out.append((t, message.topic, message.msg))
    while out[-1][1] != topics.SCAN:
        out.pop()
    end = out[-1][0]
    return [(topic, data) for t, topic, data in out
            if topic != topics.LOCALIZATION_POSE or t <= end - localisation_gap]


@pytest.mark.skipif(not (DEMO_BAG / 'metadata.yaml').exists(), reason='bundled demo bag missing')
@pytest.mark.parametrize('worker_process', [False, True], ids=['engine_in_process', 'engine_in_helper'])
def test_shutdown_in_the_middle_of_a_drive_stores_every_open_track(ros, tmp_path, worker_process):
    store_path = tmp_path / 'tracks.sqlite'
    never = 600.0   # the wall-clock idle flushes stay out of the way: only the shutdown flushes
    graph = NodeGraph([DetectorNode, TrackerNode, GlobalFrameNode, AggregatorNode], context=ros.context,
                      multithreaded=False, parameters={
                          'detector_node': {'use_point_cloud': False, 'use_camera': False,
                                            'worker_process': worker_process, 'publish_markers': False,
                                            'engine_backlog': 100000},   # the test sends faster than live
                          'tracker_node': {'publish_markers': False},
                          'global_frame_node': {'idle_flush_time': never},
                          'aggregator_node': {'store_path': str(store_path), 'idle_flush_time': never}})
    detector, tracker, global_frame, aggregator = graph.nodes
    assert detector.uses_worker == worker_process
    source = rclpy.create_node('drive', context=ros.context)
    graph.add([source])
    types = {topics.SCAN: 'sensor_msgs/msg/LaserScan', topics.ODOM: 'nav_msgs/msg/Odometry',
             topics.LOCALIZATION_POSE: 'geometry_msgs/msg/PoseWithCovarianceStamped'}
    receivers = {topics.SCAN: [detector], topics.ODOM: [tracker, global_frame],
                 topics.LOCALIZATION_POSE: [global_frame]}
    publishers = {t: source.create_publisher(message_class(m), t, SENSOR_QOS if t != topics.LOCALIZATION_POSE
                                             else STREAM_QOS) for t, m in types.items()}

    def deliver(topic: str, data: bytes) -> bool:
        before = [node.input_counts['/' + topic] for node in receivers[topic]]
        publishers[topic].publish(data)
        for _ in range(500):
            graph.spin_once(timeout_sec=0.01)
            if all(n.input_counts['/' + topic] > b for n, b in zip(receivers[topic], before)):
                return True
        return False

    # A best-effort reader may miss what comes before it has matched the writer: warm each
    # topic up with bytes that are no message (counted as undecodable and skipped).
    for topic in types:
        assert any(deliver(topic, b'\x00\x01') for _ in range(50)), topic
    scans = 0
    for topic, data in _stream(CUT_S, localisation_gap=1.0):
        assert deliver(topic, data), topic
        scans += topic == topics.SCAN
        # the helper keeps pace as with the real sensor rate: at most a second of scans behind
        for _ in range(1000):
            if detector.background_pending <= 16:
                break
            graph.spin_once(timeout_sec=0.01)

    # Work is pending at the stop: tracks still open (in the aggregator, or live in the tracker
    # and on their way to it: which, depends on how far behind the helper is at the cut),
    # tracked messages held for a fix, and with the helper, scans still being detected. That
    # open tracks reach the store is asserted below (completed_flush).
    assert aggregator.core.open_track_ids or tracker.tracker.n_tracks, 'no open track: the test would prove nothing'
    assert (detector.background_pending > 0) if worker_process else (global_frame.core.pending > 0)
    stored_before = aggregator.stored
    report = graph.shutdown()

    assert report.problems == [] and report.undelivered == {}
    assert detector.processed == scans                        # every scan's detections published
    lost_detections = tracker.error_counts['no_odometry']
    assert tracker.processed + lost_detections == detector.processed and lost_detections <= 1
    dropped = sum(v for k, v in global_frame.core.counts.items() if k.startswith('dropped_'))
    assert global_frame.core.counts['released'] + dropped == tracker.processed and dropped == 0
    assert aggregator.core.open_track_ids == [] and aggregator.store is None   # closed
    completed = {k: v for k, v in aggregator.core.counts.items() if k.startswith('completed_')}
    assert completed.get('completed_flush', 0) >= 1
    assert aggregator.stored == sum(completed.values()) > stored_before
    with TrackStore(store_path) as store:
        assert store.integrity_ok()
        assert len(store) == aggregator.stored
    for node in (detector, tracker, global_frame, aggregator):
        assert node.error_counts['callback_failed'] == 0 and node.error_counts['timer_failed'] == 0


def test_messages_the_middleware_never_delivers_do_not_hold_up_the_shutdown(ros):
    """A message a node published that its subscriber never receives (here: a best-effort writer
    and a reliable reader never match) is given up after the stall, reported as undelivered, and
    every node's hook still runs."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from pedsem_ros.nodes.base import PedsemNode
    from pedsem_ros.nodes.shutdown import STALL, shutdown_in_order

    flushed = []

    class Stage(PedsemNode):
        def on_shutdown(self) -> None:
            flushed.append(self.get_name())

    sender, receiver = (ros.add(Stage(name, context=ros.context)) for name in ('sender', 'receiver'))
    receiver.create_subscription(String, 'words', lambda msg: None,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    publisher = sender.create_publisher(String, 'words', QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    publisher.publish(String(data='never arrives'))
    report = shutdown_in_order(ros.executor, [sender, receiver], timeout=10 * STALL)
    assert report.problems == [] and report.undelivered == {'/words': 1}
    assert flushed == ['sender', 'receiver']
