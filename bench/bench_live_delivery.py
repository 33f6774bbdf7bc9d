"""Live delivery: how many messages the perception nodes receive at the sensors' real rates.

    .venv/bin/python bench/bench_live_delivery.py [--seconds 40] [--engine helper|in_process|both]

The bundled drive's sensor messages (laser, 4-layer LIDAR, camera, odometry, localisation) are
published at their recorded rates (wall-clock pacing: this is what a live graph meets) to the
detector, tracker and global frame in one process, on rclpy's single-threaded executor and on
its multi-threaded one, side by side. For each, it prints what was sent, what each node
received and published, and the rejected inputs. ``pedsem live`` uses the single-threaded
executor by default because of these figures (README, docs/replay.md).
"""
from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from pedsem_ros import topics  # noqa: E402
from pedsem_ros.bag import BagReader, message_class  # noqa: E402
from pedsem_ros.nodes.compose import NodeGraph  # noqa: E402
from pedsem_ros.nodes.detector import DetectorNode  # noqa: E402
from pedsem_ros.nodes.global_frame import GlobalFrameNode  # noqa: E402
from pedsem_ros.nodes.qos import SENSOR_QOS, STREAM_QOS  # noqa: E402
from pedsem_ros.nodes.tracker import TrackerNode  # noqa: E402

BAG = ROOT / 'bags' / 'demo_campus' / 'bag'
SENSORS = (topics.SCAN, topics.LIDAR_POINTS, topics.CAMERA_IMAGE_COMPRESSED, topics.CAMERA_INFO, topics.ODOM,
           topics.LOCALIZATION_POSE)


def run(multithreaded: bool, helper: bool, seconds: float, domain_id: int) -> str:
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    graph = NodeGraph([DetectorNode, TrackerNode, GlobalFrameNode], context=context, multithreaded=multithreaded,
                      parameters={'detector_node': {'worker_process': helper}})
    detector, tracker, global_frame = graph.nodes
    source = rclpy.create_node('drive', context=context)
    source_executor = SingleThreadedExecutor(context=context)
    source_executor.add_node(source)
    with BagReader(BAG) as bag:
        types = {t: m for t, (m, _) in bag.topics().items() if t in SENSORS}
        messages = []
        for message in bag.messages(topics=set(types), raw=True):
            if messages and (message.t_ns - messages[0][0]) * 1e-9 > seconds:
                break
            messages.append((message.t_ns, message.topic, message.msg))
    publishers = {t: source.create_publisher(message_class(m), t, STREAM_QOS if t == topics.LOCALIZATION_POSE
                                             else SENSOR_QOS) for t, m in types.items()}
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            graph.spin_once(timeout_sec=0.1)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    deadline = time.monotonic() + 20.0   # discovery: every subscription matched
    while time.monotonic() < deadline and not all(p.get_subscription_count() >= 1 for p in publishers.values()):
        source_executor.spin_once(timeout_sec=0.05)
    sent: dict[str, int] = {}
    start_wall, start_ns = time.monotonic(), messages[0][0]
    for t_ns, topic, data in messages:
        delay = (t_ns - start_ns) * 1e-9 - (time.monotonic() - start_wall)
        if delay > 0:
            time.sleep(delay)   # the sensors' own rate
        publishers[topic].publish(data)
        sent[topic] = sent.get(topic, 0) + 1
    settle = time.monotonic() + 3.0   # the last messages through the graph
    while time.monotonic() < settle:
        source_executor.spin_once(timeout_sec=0.1)
    stop.set()
    spinner.join()

    def got(node, topic: str) -> int:
        return node.io_snapshot()[0].get('/' + topic, 0)

    detections = detector.io_snapshot()[1].get('/' + topics.DETECTIONS, 0)
    line = (f"{'multi' if multithreaded else 'single':6s} {'helper' if helper else 'in-process':10s} "
            f"scans {got(detector, topics.SCAN)}/{sent.get(topics.SCAN, 0)}  "
            f"clouds {got(detector, topics.LIDAR_POINTS)}/{sent.get(topics.LIDAR_POINTS, 0)}  "
            f"detections {got(tracker, topics.DETECTIONS)}/{detections}  "
            f"odometry {got(tracker, topics.ODOM)}/{sent.get(topics.ODOM, 0)} (tracker)  "
            f"tracked {got(global_frame, topics.TRACKED)}/{tracker.processed}  "
            f"rejected {dict(detector.error_counts) | dict(tracker.error_counts) | dict(global_frame.error_counts)}")
    graph.destroy()
    source.destroy_node()
    rclpy.try_shutdown(context=context)
    return line


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seconds', type=float, default=40.0, help='seconds of the drive to play (real time)')
    parser.add_argument('--engine', choices=('helper', 'in_process', 'both'), default='helper')
    args = parser.parse_args()
    engines = {'helper': [True], 'in_process': [False], 'both': [True, False]}[args.engine]
    print('received/sent per topic (detections: received by the tracker / published by the detector)')
    domain = 120
    for helper in engines:
        for multithreaded in (False, True):
            print(run(multithreaded, helper, args.seconds, domain), flush=True)
            domain += 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
