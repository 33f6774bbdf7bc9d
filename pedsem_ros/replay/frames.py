"""``/tf`` and ``/tf_static`` for the replay's output bag, so viewers chain every frame.

The graph itself publishes no transforms (on a vehicle the odometry driver and the
localisation do). A replay's bag holds detections in ``base_link``, tracks in ``odom`` and
tracks and maps in ``map``: to show them together Foxglove and RViz need

* ``odom -> base_link``: one transform per odometry message the graph was given;
* ``map -> odom``: the global frame node's ``T_map_odom`` each time the one it used changes;
* ``base_link -> <sensor>`` on ``/tf_static``: the detector's sensor poses (``laser_pose``, ...).

Messages are CDR bytes of ``tf2_msgs/msg/TFMessage`` (which need not be installed for rclpy),
written directly (:mod:`pedsem_ros.conversions.cdr`) and recorded with rosbags, which knows the type. Frame names lose a leading
slash (a ROS 1 bag's ``/odom`` is ``odom``).
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from ..conversions.cdr import encode_tf_message
from ..core.geometry import Pose2D, rpy_to_quaternion, yaw_to_quaternion

__all__ = ['TF_TYPE', 'Transform', 'tf_message', 'odometry_transform', 'map_odom_transform', 'sensor_transforms']

TF_TYPE = 'tf2_msgs/msg/TFMessage'
#: ``(stamp ns, parent, child, (x, y, z) m, quaternion (x, y, z, w))``
Transform = tuple[int, str, str, Sequence[float], Sequence[float]]


def _frame(name: str) -> str:
    return str(name).lstrip('/')


def tf_message(transforms: Iterable[Transform]) -> bytes:
    """CDR bytes of a ``tf2_msgs/msg/TFMessage`` holding ``transforms``
    (:func:`~pedsem_ros.conversions.cdr.encode_tf_message`; ``bench/bench_message_codecs.py``)."""
    return encode_tf_message([(int(t_ns // 1_000_000_000), int(t_ns % 1_000_000_000), _frame(parent), _frame(child),
                               tuple(float(v) for v in xyz), tuple(float(v) for v in q))
                              for t_ns, parent, child, xyz, q in transforms])


def odometry_transform(msg: Any) -> Transform:
    """``parent -> child`` of an odometry message (rclpy or rosbags object: the same fields)."""
    stamp = msg.header.stamp
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return (int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec), _frame(msg.header.frame_id),
            _frame(msg.child_frame_id), (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


def map_odom_transform(stamp_s: float, pose: Pose2D, map_frame: str, odom_frame: str) -> Transform:
    """``map -> odom`` from the planar ``T_map_odom`` valid at ``stamp_s`` (s)."""
    return (int(round(stamp_s * 1e9)), map_frame, odom_frame, (pose.x, pose.y, 0.0),
            tuple(float(v) for v in yaw_to_quaternion(pose.yaw)))


def sensor_transforms(stamp_ns: int, base_frame: str, sensors: Iterable[tuple[str, Sequence[float]]]) -> list[Transform]:
    """``base_frame -> sensor`` for each ``(frame, [x, y, z, roll, pitch, yaw])`` (m, rad, fixed axes)."""
    out = []
    for frame, pose in sensors:
        x, y, z, roll, pitch, yaw = (float(v) for v in pose)
        q = np.asarray(rpy_to_quaternion(roll, pitch, yaw), dtype=np.float64)
        out.append((int(stamp_ns), base_frame, frame, (x, y, z), tuple(q.tolist())))
    return out
