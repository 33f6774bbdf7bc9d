"""No input kills a node: garbage of every kind on every subscribed topic of the whole graph is
counted by the node that receives it, and the graph goes on working."""
from __future__ import annotations

import struct

import pytest
from rclpy.serialization import serialize_message

from pedsem_ros import topics
from pedsem_ros.core.geometry import Pose2D
from pedsem_ros.live import NODES, node_class
from pedsem_ros.nodes.compose import NodeGraph
from test_tracking_nodes import det_msg, odom_msg


def _payloads(msg_type: type) -> dict[str, bytes]:
    """Bytes that are not a well-formed ``msg_type``, one per kind of header or damage."""
    valid = serialize_message(msg_type())
    body = bytes(range(256)) * 2
    return {
        'plain CDR LE, garbage body': b'\x00\x01\x00\x00' + body,
        'plain CDR BE, garbage body': b'\x00\x00\x00\x00' + body[::-1],
        'unknown encapsulation c0 15': b'\xc0\x15\x00\x00' + body,
        'XCDR2 header 00 07, zero body': b'\x00\x07\x00\x00' + bytes(64),
        'header only': b'\x00\x01\x00\x00',
        'two bytes': b'\x00\x01',
        'truncated valid message': valid[:max(5, len(valid) // 2)],
        'length far beyond the buffer': b'\x00\x01\x00\x00' + struct.pack('<II', 0, 0) + b'\xff' * 60,
    }


@pytest.fixture
def graph(ros, tmp_path):
    parameters = {
        'detector': {'worker_process': False},
        'aggregator': {'store_path': str(tmp_path / 'tracks.sqlite')},
        'activity_learner': {'relearn_period': 0.0},
    }
    classes = [node_class(role) for role in NODES]
    graph = NodeGraph(classes, context=ros.context, multithreaded=False,
                      parameters={cls.NODE_NAME: parameters.get(role, {}) for role, cls in zip(NODES, classes)})
    for node in graph.nodes:
        ros.executor.add_node(node)
    try:
        yield graph
    finally:
        graph.shutdown()


def test_garbage_on_every_topic_is_counted_and_every_node_goes_on(graph, ros):
    source = ros.node('garbage_source')
    targets: dict[str, tuple] = {}   # topic -> (publisher, payloads, the nodes subscribed to it)
    for node in graph.nodes:
        for subscription in node.subscriptions:
            topic = subscription.topic_name
            if topic not in targets:
                publisher = source.create_publisher(subscription.msg_type, topic, subscription.qos_profile)
                targets[topic] = (publisher, _payloads(subscription.msg_type), [])
            targets[topic][2].append(node)
    for topic in (topics.SCAN, topics.LIDAR_POINTS, topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_COMPRESSED,
                  topics.CAMERA_INFO, topics.ODOM, topics.LOCALIZATION_POSE, topics.DETECTIONS, topics.TRACKED,
                  topics.TRACKED_MAP, topics.COMPLETED_TRACKS, topics.ACTIVITY_LAYERS, topics.ROAD_PRIOR_GRID):
        assert '/' + topic in targets, f'/{topic} is not subscribed to: the test would not cover it'
    assert ros.spin_until(lambda: all(p.get_subscription_count() >= len(n) for p, _, n in targets.values()),
                          timeout=20)

    sent = dict.fromkeys((n.get_name() for n in graph.nodes), 0)
    for topic, (publisher, payloads, receivers) in targets.items():
        for kind, data in payloads.items():
            before = [node.input_counts[topic] for node in receivers]
            publisher.publish(data)
            # one at a time: a best-effort sensor profile keeps 5, and each must be seen
            assert ros.spin_until(lambda: all(node.input_counts[topic] > count
                                              for node, count in zip(receivers, before)), timeout=10), (topic, kind)
            for node in receivers:
                sent[node.get_name()] += 1
    for node in graph.nodes:
        rejected = sum(node.error_counts.values())
        assert rejected == sent[node.get_name()], (node.get_name(), dict(node.error_counts))
        assert node.error_counts['undecodable'] >= sent[node.get_name()] // 2, dict(node.error_counts)
        assert node.error_counts['callback_failed'] == 0, dict(node.error_counts)

    # ... and the graph still works: odometry and a detection become a tracked message.
    tracker = graph.node('tracker_node')
    odom_pub = targets['/' + topics.ODOM][0]
    det_pub = targets['/' + topics.DETECTIONS][0]
    processed = tracker.processed
    for k in range(3):
        odom_pub.publish(odom_msg(1.0 + 0.1 * k, Pose2D(0.1 * k, 0.0, 0.0)))
        assert ros.spin_until(lambda: tracker.odometry.newest is not None
                              and tracker.odometry.newest >= 1.0 + 0.1 * k - 1e-9, timeout=5)
    # the second detection message, a reorder window later, releases the first
    det_pub.publish(det_msg(1.05, [[3.0, 1.0]]))
    det_pub.publish(det_msg(1.05 + tracker.params.reorder_window, [[3.0, 1.1]]))
    assert ros.spin_until(lambda: tracker.processed > processed, timeout=5)
