"""What a message costs in Python: rclpy's message objects against the CDR views, side by side.

    .venv/bin/python bench/bench_message_codecs.py [--n 5000]

Prints, per message type of the graph's hot topics, the time to turn received bytes into
something a callback reads (rclpy ``deserialize_message`` vs :mod:`pedsem_ros.conversions.cdr`),
the time to produce the bytes a publisher sends (``encode_tracks`` + ``serialize_message`` vs
``encode_tracks(serialized=True)``; an odometry message to the replay's ``/tf`` bytes with rosbags'
objects vs :mod:`pedsem_ros.replay.frames`), and one publish-to-callback hop between two nodes in one
process on the events executor, with a message-object subscription and with a ``view``
subscription. All in one run, so the ratios hold whatever the machine's speed that minute.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

from pedsem_ros.conversions import cdr  # noqa: E402
from pedsem_ros.conversions.encoding import TRACK_DTYPE, encode_tracks  # noqa: E402
from pedsem_ros.conversions.time import to_time_msg  # noqa: E402
from pedsem_ros.nodes.base import PedsemNode  # noqa: E402
from pedsem_ros.testing import RosHarness  # noqa: E402


def per_call_us(function, n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        function()
    return 1e6 * (time.perf_counter() - start) / n


def hop_us(kind: type, message, view: bool, n: int, domain_id: int) -> float:
    """Publish the message's bytes and spin until the other node's callback has run, n times."""
    ros = RosHarness(domain_id, executor_class=EventsExecutor)
    try:
        source = ros.add(PedsemNode('codec_source', context=ros.context))
        sink = ros.add(PedsemNode('codec_sink', context=ros.context))
        got = [0]
        publisher = source.create_publisher(kind, 'codec_bench', 100)
        sink.create_subscription(kind, 'codec_bench', lambda msg: got.__setitem__(0, got[0] + 1), 100, view=view)
        ros.spin_until(lambda: publisher.get_subscription_count() >= 1, timeout=10.0)
        data = serialize_message(message)
        start = time.perf_counter()
        for i in range(n):
            publisher.publish(data)
            ros.spin_until(lambda: got[0] > i, timeout=10.0)
        return 1e6 * (time.perf_counter() - start) / n
    finally:
        ros.shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--n', type=int, default=5000, help='repetitions per figure')
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    odometry = Odometry()
    odometry.header.frame_id, odometry.child_frame_id = 'odom', 'base_link'
    odometry.pose.covariance = rng.normal(size=36)
    pose = PoseWithCovarianceStamped()
    pose.header.frame_id = 'map'
    tracks = np.zeros(8, TRACK_DTYPE)       # a typical tracked-pedestrians message
    tracks['x'] = rng.normal(size=8)
    stamp = to_time_msg(12.5)
    cloud = encode_tracks(tracks, stamp=stamp)
    cases = (('nav_msgs/Odometry', Odometry, odometry, cdr.decode_odometry),
             ('geometry_msgs/PoseWithCovarianceStamped', PoseWithCovarianceStamped, pose,
              cdr.decode_pose_with_covariance_stamped),
             ('PointCloud2 (8 tracked pedestrians)', PointCloud2, cloud, cdr.decode_pointcloud2))
    print(f'{"decode the received bytes":42s} {"rclpy object":>14s} {"CDR view":>10s} {"ratio":>7s}')
    for name, kind, message, decode in cases:
        data = serialize_message(message)
        slow = per_call_us(lambda: deserialize_message(data, kind), args.n)
        fast = per_call_us(lambda: decode(data), args.n)
        print(f'{name:42s} {slow:11.1f} us {fast:7.1f} us {slow / fast:6.1f}x')
    slow = per_call_us(lambda: serialize_message(encode_tracks(tracks, stamp=stamp)), args.n)
    fast = per_call_us(lambda: encode_tracks(tracks, stamp=stamp, serialized=True), args.n)
    print(f'{"encode 8 tracked pedestrians to bytes":42s} {slow:11.1f} us {fast:7.1f} us {slow / fast:6.1f}x')
    # the replay's /tf per odometry message (replay/frames.py): rosbags objects against direct CDR
    from rosbags.typesys import Stores, get_typestore

    from pedsem_ros.replay.frames import odometry_transform, tf_message
    store = get_typestore(Stores.ROS2_JAZZY)
    data = serialize_message(odometry)

    def with_rosbags() -> None:
        t = odometry_transform(store.deserialize_cdr(data, 'nav_msgs/msg/Odometry'))
        types = store.types
        header = types['std_msgs/msg/Header'](stamp=types['builtin_interfaces/msg/Time'](sec=0, nanosec=t[0]),
                                              frame_id=t[1])
        transform = types['geometry_msgs/msg/Transform'](translation=types['geometry_msgs/msg/Vector3'](*t[3]),
                                                         rotation=types['geometry_msgs/msg/Quaternion'](*t[4]))
        msg = types['tf2_msgs/msg/TFMessage'](transforms=[types['geometry_msgs/msg/TransformStamped'](
            header=header, child_frame_id=t[2], transform=transform)])
        store.serialize_cdr(msg, 'tf2_msgs/msg/TFMessage')

    slow = per_call_us(with_rosbags, args.n)
    fast = per_call_us(lambda: tf_message([odometry_transform(cdr.decode_odometry(data))]), args.n)
    print(f'{"odometry bytes -> /tf bytes (rosbags/CDR)":42s} {slow:11.1f} us {fast:7.1f} us {slow / fast:6.1f}x')
    print()
    print(f'{"one hop, node to node (events executor)":42s} {"object sub":>14s} {"view sub":>10s} {"ratio":>7s}')
    hops = max(500, args.n // 5)
    for name, kind, message, _ in cases[::2]:
        slow = hop_us(kind, message, False, hops, 231)
        fast = hop_us(kind, message, True, hops, 232)
        print(f'{name:42s} {slow:11.1f} us {fast:7.1f} us {slow / fast:6.1f}x')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
