"""global_frame_node: tracked pedestrians from ``odom`` into ``map`` at their own timestamps.

Subscribes ``pedestrians/tracked`` (``odom``), ``odom`` and ``localization/pose`` (``map``);
publishes ``pedestrians/tracked_map``. The logic (hold queue, ``T_map_odom`` from the latest
fix, jump splitting) is :class:`pedsem_ros.perception.global_frame.GlobalFrameTransformer`.
Messages held or dropped by the core are counted and logged here under the core's reasons.
When no input has arrived for ``idle_flush_time`` seconds of wall time, the held messages are
decided at once (released with the latest usable fix, or dropped); :meth:`GlobalFrameNode.flush`
does the same on request (replay, at the end of each drive, with the idle flush off).
"""
from __future__ import annotations

import collections
import math
import time
from typing import Any

from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import PointCloud2

from pedsem_ros import topics
from pedsem_ros.conversions.encoding import EncodingError, decode_tracks, encode_tracks
from pedsem_ros.conversions.poses import PoseMessageError, localisation_pose
from pedsem_ros.conversions.time import same_frame, time_msg_to_sec, to_time_msg
from pedsem_ros.core.geometry import Pose2D
from pedsem_ros.nodes.base import Param, PedsemNode, run_node
from pedsem_ros.nodes.qos import SENSOR_QOS, STREAM_QOS
from pedsem_ros.nodes.tracker import OdometryMessageError, odometry_pose
from pedsem_ros.perception.global_frame import GlobalFrameError, GlobalFrameTransformer, Released

__all__ = ['GlobalFrameNode', 'main']

CORE_KEYS = ('max_hold_time', 'max_localisation_age', 'jump_distance', 'jump_angle', 'jump_confirm_time',
             'odom_buffer_duration',
             'odom_max_extrapolation', 'max_pending')

_DROP_MESSAGES = {
    'no_localisation': 'tracked message dropped: no localisation fix at or before its stamp',
    'stale_localisation': 'tracked message dropped: the latest localisation fix is older than max_localisation_age',
    'queue_full': 'tracked message dropped: the hold queue is full',
}


LOCALISATION_SOURCES = ('topic', 'odometry')


def _localisation_source(value: str) -> str | None:
    return None if value in LOCALISATION_SOURCES else f'localisation_source must be one of {LOCALISATION_SOURCES}'


class GlobalFrameNode(PedsemNode):
    """odom -> map for tracked pedestrians (see the module docstring)."""

    NODE_NAME = 'global_frame_node'
    CONFIG_NAME = 'global_frame'
    PARAMETERS = (
        Param('map_frame', 'map', 'frame of the localisation pose and of the output', read_only=True),
        Param('odom_frame', 'odom', 'frame of the odometry and of the input tracks', read_only=True),
        Param('base_frame', 'base_link', 'odometry child frame', read_only=True),
        Param('max_hold_time', 1.0, 'longest a tracked message waits for localisation, s (data time)',
              min=0.01, max=30.0, read_only=True),
        Param('max_localisation_age', 4.0, 'oldest localisation fix still used when the hold expires, s',
              min=0.01, max=60.0, read_only=True),
        Param('jump_distance', 0.5, 'a localisation correction larger than this splits the tracks, m',
              min=0.05, max=100.0, read_only=True),
        Param('jump_angle', 0.05, 'a localisation correction in yaw larger than this splits the tracks, rad',
              min=0.01, max=3.14159, read_only=True),
        Param('jump_confirm_time', 3.0, 'a localisation jump is accepted only after its fixes agreed for this '
              'long; one that snaps back sooner is ignored, s (0: accept at once)', min=0.0, max=30.0, read_only=True),
        Param('odom_buffer_duration', 10.0, 'seconds of odometry kept for interpolation, s', min=0.5, max=600.0,
              read_only=True),
        Param('odom_max_extrapolation', 0.05, 'how far a localisation stamp may lie beyond the odometry, s',
              min=0.0, max=1.0, read_only=True),
        Param('max_pending', 200, 'tracked messages held at most', min=1, max=100000, read_only=True),
        Param('idle_flush_time', 2.0, 'with no input for this long (wall time), held messages are decided, s '
              '(0: never; replay sets 0 and decides them at the end of each drive)', min=0.0, max=600.0),
        Param('localisation_source', 'topic', "where the pose in the map frame comes from: 'topic' "
              "(localization/pose) or 'odometry' (no localisation: the map frame is the odometry frame, "
              'and the tracks drift as the odometry does)', validator=_localisation_source, read_only=True),
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self.core = GlobalFrameTransformer(**{k: getattr(self.params, k) for k in CORE_KEYS})
        self._reported: dict[str, int] = {}
        self._last_input_wall = time.monotonic()
        self.published = 0
        #: ``(stamp s, T_map_odom)`` each time the transform of the released messages changed;
        #: ``pedsem replay`` takes them (:meth:`take_transforms_used`) for its bag's /tf.
        self.transforms_used: collections.deque[tuple[float, Pose2D]] = collections.deque(maxlen=10_000)
        self._last_transform: Pose2D | None = None
        self.pub = self.create_publisher(PointCloud2, topics.TRACKED_MAP, STREAM_QOS)
        self.create_subscription(Odometry, topics.ODOM, self._on_odometry, SENSOR_QOS, view=True)
        self._odometry_is_map = self.params.localisation_source == 'odometry'
        self._next_odometry_fix = -math.inf
        self._last_transform = None
        if self._odometry_is_map:
            self.get_logger().warning(f'localisation_source is odometry: {self.params.map_frame} is '
                                      f'{self.params.odom_frame}, and the tracks drift as the odometry does')
        else:
            self.create_subscription(PoseWithCovarianceStamped, topics.LOCALIZATION_POSE, self._on_localisation,
                                     STREAM_QOS, view=True)
        self.create_subscription(PointCloud2, topics.TRACKED, self._on_tracks, STREAM_QOS, view=True)
        self._idle_timer = self.create_timer(0.25, self._on_idle_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def take_transforms_used(self) -> list[tuple[float, Pose2D]]:
        """The ``(stamp s, T_map_odom)`` changes since the last call (oldest first)."""
        taken = list(self.transforms_used)
        self.transforms_used.clear()
        return taken

    def reset(self) -> None:
        """Forget odometry, localisation and held messages (between replayed drives)."""
        self.core = GlobalFrameTransformer(**{k: getattr(self.params, k) for k in CORE_KEYS})
        self._reported = {}
        self._next_odometry_fix = -math.inf

    # ------------------------------------------------------------------ callbacks
    def _on_odometry(self, msg: Odometry) -> None:
        self._last_input_wall = time.monotonic()
        try:
            stamp, pose = odometry_pose(msg, self.params.odom_frame, self.params.base_frame)
            self.core.add_odometry(stamp, pose)
            if self._odometry_is_map and stamp >= self._next_odometry_fix:
                # map = odom: the odometry pose is the fix. One every quarter of
                # max_localisation_age is enough for every held message, and keeps the fix history
                # long (at the odometry's own rate it would cover seconds only).
                self.core.add_localisation(stamp, pose)
                self._next_odometry_fix = stamp + 0.25 * self.params.max_localisation_age
        except (OdometryMessageError, GlobalFrameError) as err:
            self.count_error(err.reason, str(err))
            return
        self._publish(self.core.process())

    def _on_localisation(self, msg: PoseWithCovarianceStamped) -> None:
        self._last_input_wall = time.monotonic()
        try:
            stamp, pose = localisation_pose(msg, self.params.map_frame)
        except PoseMessageError as err:
            self.count_error(err.reason, str(err))
            return
        jumps_before = self.core.counts['jumps']
        rejected_before = self.core.counts['jumps_rejected']
        try:
            self.core.add_localisation(stamp, pose)
        except GlobalFrameError as err:
            self.count_error(err.reason, str(err))
            return
        self._publish(self.core.process())
        if self.core.counts['jumps'] > jumps_before:
            fix = self.core.latest_fix
            self.get_logger().warning(
                f'localisation jump at {fix.stamp:.3f} s ({fix.correction_distance:.2f} m, '
                f'{fix.correction_angle:.3f} rad): tracks crossing it are split')
        if self.core.counts['jumps_rejected'] > rejected_before:
            self.get_logger().warning('transient localisation jump ignored (it snapped back within '
                                      f'{self.params.jump_confirm_time} s); odometry bridged it')

    def _on_tracks(self, msg: PointCloud2) -> None:
        self._last_input_wall = time.monotonic()
        if not same_frame(msg.header.frame_id, self.params.odom_frame):
            self.count_error('wrong_frame', f'tracked pedestrians in {msg.header.frame_id!r}, expected '
                                            f'{self.params.odom_frame!r}')
            return
        try:
            rows = decode_tracks(msg)
        except EncodingError as err:
            self.count_error('bad_encoding', str(err))
            return
        try:
            self.core.add_tracks(time_msg_to_sec(msg.header.stamp), rows)
        except GlobalFrameError as err:
            self.count_error(err.reason, str(err))
            return
        self._publish(self.core.process())

    def flush(self) -> None:
        """Decide every held message now (end of data): released with the latest usable fix, or
        dropped, by the same rules as an idle flush."""
        self._publish(self.core.process(force=True))

    def _on_idle_timer(self) -> None:
        idle = self.params.idle_flush_time
        if idle > 0.0 and self.core.pending and time.monotonic() - self._last_input_wall >= idle:
            self._publish(self.core.process(force=True))

    # ------------------------------------------------------------------ output
    def _publish(self, released: list[Released]) -> None:
        for item in released:
            if item.map_from_odom is not None and item.map_from_odom != self._last_transform:
                self._last_transform = item.map_from_odom
                self.transforms_used.append((item.stamp, item.map_from_odom))
            self.pub.publish(encode_tracks(item.rows, frame_id=self.params.map_frame, stamp=to_time_msg(item.stamp),
                                           serialized=True))
            self.published += 1
        self._report_core_counts()

    def _report_core_counts(self) -> None:
        """Mirror the core's drop counters into the node's counted, logged errors."""
        for key, value in self.core.counts.items():
            if not key.startswith('dropped_') and key not in ('localisation_without_odometry', 'localisation_too_old'):
                continue
            new = value - self._reported.get(key, 0)
            if new <= 0:
                continue
            self._reported[key] = value
            reason = key[len('dropped_'):] if key.startswith('dropped_') else key
            text = _DROP_MESSAGES.get(reason, f'{reason.replace("_", " ")}')
            for _ in range(new):
                self.count_error(reason, text)

    def on_shutdown(self) -> None:
        """Decide every held message before the node goes away (published if ROS is still up)."""
        released = self.core.process(force=True)
        if self.context.ok():
            self._publish(released)


def main(args: list[str] | None = None) -> int:
    """Console entry point ``global_frame_node``."""
    return run_node(GlobalFrameNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
