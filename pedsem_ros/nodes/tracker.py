"""tracker_node: multi-target pedestrian tracking in ``odom`` with ego-motion compensation.

Subscribes ``pedestrians/detections`` (``base_link``) and ``odom``; publishes
``pedestrians/tracked`` (``odom``) and ``pedestrians/track_markers``. Each detection message is
moved into ``odom`` with the odometry pose interpolated at its stamp and fused by
:class:`pedsem_ros.perception.tracking.MultiTargetTracker`. A detection message whose stamp the
odometry has not reached yet waits (at most ``max_held_detections`` messages) for the odometry;
the pose is always interpolated, never extrapolated, so the tracks do not depend on which of
the two arrived first. Detections of several sensors (laser, LIDAR) are fused in stamp order:
each message waits until one stamped ``reorder_window`` later has arrived
(:class:`pedsem_ros.core.reorder.ReorderBuffer`), and one that arrives later than that behind a
newer one is counted ``out_of_order``. :meth:`TrackerNode.flush` (end of data) releases the held
ones, extrapolating the odometry by up to ``odom_max_extrapolation``.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from nav_msgs.msg import Odometry
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from pedsem_ros import topics
from pedsem_ros.conversions import markers
from pedsem_ros.conversions.encoding import EncodingError, decode_detections, encode_tracks
from pedsem_ros.conversions.poses import PoseMessageError, planar_pose
from pedsem_ros.conversions.time import same_frame, time_msg_to_sec, to_time_msg
from pedsem_ros.core.geometry import Pose2D
from pedsem_ros.core.pose_buffer import ExtrapolationError, PlanarPoseBuffer, PoseBufferError
from pedsem_ros.core.reorder import ReorderBuffer
from pedsem_ros.nodes.base import Param, PedsemNode, run_node
from pedsem_ros.nodes.qos import SENSOR_QOS, STREAM_QOS
from pedsem_ros.perception.tracking import (
    STATUS_CONFIRMED,
    STATUS_TENTATIVE,
    MultiTargetTracker,
    OutOfOrderError,
    TrackingError,
    base_to_odom,
)

__all__ = ['TrackerNode', 'odometry_pose', 'main']

#: Tracker hyperparameters that are passed unchanged to MultiTargetTracker.
TRACKER_KEYS = ('measurement_std', 'measurement_std_per_metre', 'acceleration_noise', 'initial_velocity_std',
                'gate_probability', 'max_association_distance', 'min_confidence', 'birth_min_confidence',
                'min_birth_separation', 'confirm_hits', 'tentative_max_coast_time', 'max_coast_time',
                'max_position_std', 'max_tracks')


class OdometryMessageError(ValueError):
    """An odometry message that cannot be used; ``reason`` is the counter name."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def odometry_pose(msg: Odometry, odom_frame: str, base_frame: str) -> tuple[float, Pose2D]:
    """``(stamp s, pose of base_link in odom)`` of a ``nav_msgs/Odometry``, frames checked."""
    if not (same_frame(msg.header.frame_id, odom_frame) and same_frame(msg.child_frame_id, base_frame)):
        raise OdometryMessageError('wrong_frame', f'odometry is {msg.header.frame_id!r} -> {msg.child_frame_id!r}, '
                                                  f'expected {odom_frame!r} -> {base_frame!r}')
    try:
        pose = planar_pose(msg.pose.pose)
    except PoseMessageError as err:
        raise OdometryMessageError('bad_odometry', f'odometry {err}') from err
    return time_msg_to_sec(msg.header.stamp), pose


def _positive(value: Any) -> str | None:
    return None if value > 0 else f'{value!r} must be > 0'


def _open_unit(value: Any) -> str | None:
    return None if 0.0 < value < 1.0 else f'{value!r} must lie strictly between 0 and 1'


class TrackerNode(PedsemNode):
    """Pedestrian tracker (see the module docstring)."""

    NODE_NAME = 'tracker_node'
    CONFIG_NAME = 'tracker'
    PARAMETERS = (
        Param('odom_frame', 'odom', 'frame of the odometry and of the published tracks', read_only=True),
        Param('base_frame', 'base_link', 'vehicle frame: odometry child frame and frame of the detections',
              read_only=True),
        Param('measurement_std', 0.1, 'detection position standard deviation at range 0, m', min=0.01, max=2.0),
        Param('measurement_std_per_metre', 0.005, 'growth of the detection standard deviation with range, m/m',
              min=0.0, max=0.2),
        Param('acceleration_noise', 1.0, 'white-noise acceleration spectral density of a pedestrian, m^2/s^3',
              min=0.001, max=100.0),
        Param('initial_velocity_std', 1.0, 'velocity standard deviation of a new track, m/s', min=0.01, max=10.0),
        Param('gate_probability', 0.99, 'chi-square (2 dof) probability of the association gate',
              min=0.5, max=0.999999, validator=_open_unit),
        Param('max_association_distance', 1.0, 'Euclidean gate between prediction and detection, m',
              min=0.05, max=10.0),
        Param('min_confidence', 0.2, 'detections with a lower confidence are ignored', min=0.0, max=1.0),
        Param('birth_min_confidence', 0.3, 'only detections at least this confident start tracks', min=0.0, max=1.0),
        Param('min_birth_separation', 0.4, 'no track starts within this distance of a predicted track, m',
              min=0.0, max=5.0),
        Param('confirm_hits', 3, 'detections needed to confirm a tentative track', min=1, max=100),
        Param('tentative_max_coast_time', 0.3, 'a tentative track unobserved for longer is deleted, s',
              min=0.01, max=10.0),
        Param('max_coast_time', 1.0, 'a confirmed track unobserved for longer is deleted, s', min=0.05, max=30.0),
        Param('max_position_std', 1.0, 'a track with a larger position standard deviation is deleted, m',
              min=0.05, max=20.0),
        Param('max_tracks', 500, 'live tracks at most; further births are refused', min=1, max=100000),
        Param('odom_buffer_duration', 10.0, 'seconds of odometry kept for interpolation, s', min=0.5, max=600.0),
        Param('odom_max_extrapolation', 0.05, 'at the end of data (flush), how far a held detection stamp '
              'may lie beyond the odometry, s',
              min=0.0, max=1.0),
        Param('max_held_detections', 50, 'detection messages held (for the reorder window and while the '
              'odometry catches up)', min=1, max=10000),
        # 0.2 s: a 10 Hz spinning LIDAR stamps a revolution when it starts and publishes it one
        # period (0.1 s) later, and detection takes up to about one more period; a laser scan
        # stamped meanwhile arrives first. With a single sensor, 0 adds no latency.
        Param('reorder_window', 0.2, 'detections of several sensors are put in stamp order when they arrive '
              'at most this far behind a newer one, s (message time; 0: one sensor, no wait)',
              min=0.0, max=5.0, read_only=True),
        Param('publish_markers', True, 'publish pedestrians/track_markers for RViz'),
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self.tracker = MultiTargetTracker(**{k: getattr(self.params, k) for k in TRACKER_KEYS})
        # capacity: 200 Hz odometry over the kept duration
        self.odometry = PlanarPoseBuffer(max_duration=self.params.odom_buffer_duration,
                                          max_extrapolation=self.params.odom_max_extrapolation,
                                          capacity=max(64, int(self.params.odom_buffer_duration * 200)))
        self._held: ReorderBuffer[np.ndarray] = ReorderBuffer(self.params.reorder_window,
                                                              capacity=self.params.max_held_detections)
        self.processed = 0
        self.pub_tracks = self.create_publisher(PointCloud2, topics.TRACKED, STREAM_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, topics.TRACK_MARKERS, STREAM_QOS)
        self.create_subscription(Odometry, topics.ODOM, self._on_odometry, SENSOR_QOS, view=True)
        self.create_subscription(PointCloud2, topics.DETECTIONS, self._on_detections, STREAM_QOS, view=True)

    def reset(self) -> None:
        """Drop every track, the odometry and the held detections (between replayed drives)."""
        self.tracker = MultiTargetTracker(**{k: getattr(self.params, k) for k in TRACKER_KEYS})
        self.odometry.clear()
        self._held.clear()

    def on_parameters_changed(self, names: list[str]) -> None:
        # Hyperparameters take effect at once (the gate follows gate_probability); live tracks are kept.
        for name in names:
            if name in TRACKER_KEYS:
                setattr(self.tracker, name, getattr(self.params, name))

    # ------------------------------------------------------------------ callbacks
    def _on_odometry(self, msg: Odometry) -> None:
        try:
            stamp, pose = odometry_pose(msg, self.params.odom_frame, self.params.base_frame)
            self.odometry.add(stamp, pose)
        except OdometryMessageError as err:
            self.count_error(err.reason, str(err))
            return
        except PoseBufferError as err:
            self.count_error('odometry_out_of_order', f'odometry rejected: {err}')
            return
        self._drain()

    def _on_detections(self, msg: PointCloud2) -> None:
        if not same_frame(msg.header.frame_id, self.params.base_frame):
            self.count_error('wrong_frame', f'detections in {msg.header.frame_id!r}, expected '
                                            f'{self.params.base_frame!r}')
            return
        try:
            detections = decode_detections(msg)
        except EncodingError as err:
            self.count_error('bad_encoding', str(err))
            return
        stamp = time_msg_to_sec(msg.header.stamp)
        if not self._held.push(stamp, detections):
            self.count_error('out_of_order', f'detections at {stamp:.3f} s arrived more than reorder_window '
                                             f'behind newer ones ({self._held.released_until:.3f} s)')
            return
        self._drain()
        while len(self._held) > self.params.max_held_detections:
            old_stamp, _ = self._held.pop_oldest()
            self.count_error('no_odometry', f'no odometry reached the detections at {old_stamp:.3f} s')

    def flush(self) -> None:
        """Process the held detections the odometry nearly covers (end of data): at most
        ``odom_max_extrapolation`` beyond the newest odometry."""
        self._drain(extrapolation=self.params.odom_max_extrapolation)

    def on_shutdown(self) -> None:
        """Process the held detections (as :meth:`flush`); those the odometry never reached are
        counted as lost (``no_odometry``)."""
        self.flush()
        for stamp, _ in self._held.pop_all():
            self.count_error('no_odometry', f'shutdown: no odometry reached the detections at {stamp:.3f} s')

    def _drain(self, extrapolation: float | None = None) -> None:
        """Process held detection messages in stamp order, as far as the odometry covers them
        (and, unless ``extrapolation`` is given at the end of data, the reorder window).

        A message waits until odometry at or after its stamp has arrived, so the pose is always
        interpolated: its result does not depend on whether the detections or the odometry came
        first (live, a detector in a helper process, or a replay that lets it run ahead)."""
        newest = self.odometry.newest
        if newest is None:
            return
        if extrapolation is None:
            ready = self._held.pop_ready(until=newest)
        else:
            ready = self._held.pop_all(until=newest + extrapolation)
        for stamp, detections in ready:
            try:
                pose = self.odometry.lookup(stamp)
            except ExtrapolationError as err:
                self.count_error('odometry_too_old', f'detections at {stamp:.3f} s: {err}')
                continue
            self._process(stamp, detections, pose)

    def _process(self, stamp: float, detections: np.ndarray, pose: Pose2D) -> None:
        xy_base = np.column_stack([detections['x'], detections['y']]).astype(np.float64)
        try:
            rows = self.tracker.step(stamp, base_to_odom(xy_base, pose.x, pose.y, pose.yaw),
                                     confidence=detections['confidence'].astype(np.float64),
                                     ranges=np.hypot(xy_base[:, 0], xy_base[:, 1]))
        except OutOfOrderError as err:
            self.count_error('out_of_order', str(err))
            return
        except TrackingError as err:
            self.count_error('bad_detections', str(err))
            return
        self.processed += 1
        header_stamp = to_time_msg(stamp)
        self.pub_tracks.publish(encode_tracks(rows, frame_id=self.params.odom_frame, stamp=header_stamp,
                                             serialized=True))
        if self.params.publish_markers:
            self.pub_markers.publish(self._markers(rows, header_stamp))

    def _markers(self, rows: np.ndarray, stamp) -> MarkerArray:
        frame = self.params.odom_frame
        out = []
        confirmed = rows[rows['status'] == STATUS_CONFIRMED]
        tentative = rows[rows['status'] == STATUS_TENTATIVE]
        if len(confirmed):
            xy = np.column_stack([confirmed['x'], confirmed['y']])
            out.append(markers.sphere_list(xy, frame, stamp, ns='confirmed', scale=0.4, rgba=(0.1, 0.8, 0.2, 0.9)))
            speed = np.hypot(confirmed['vx'], confirmed['vy'])
            out += markers.arrows(xy, np.arctan2(confirmed['vy'], confirmed['vx']), np.maximum(speed, 0.05),
                                  frame, stamp, ns='velocity', rgba=(0.1, 0.4, 1.0, 0.9))
            out += markers.texts(xy + [0.0, 0.4], [str(int(i)) for i in confirmed['track_id']], frame, stamp,
                                 ns='ids')
        if len(tentative):
            xy = np.column_stack([tentative['x'], tentative['y']])
            out.append(markers.sphere_list(xy, frame, stamp, ns='tentative', scale=0.25, rgba=(0.6, 0.6, 0.6, 0.6)))
        return markers.marker_array(out, frame, stamp)


def main(args: list[str] | None = None) -> int:
    """Console entry point ``tracker_node``."""
    return run_node(TrackerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
