"""``geometry_msgs`` poses as planar poses (x, y, yaw), checked.

Works on rclpy messages and on the CDR views of :mod:`pedsem_ros.conversions.cdr` alike (only
the fields ``position.x/y`` and ``orientation.x/y/z/w`` are read).
"""
from __future__ import annotations

import math
from typing import Any

from pedsem_ros.conversions.time import same_frame, time_msg_to_sec
from pedsem_ros.core.geometry import Pose2D, wrap_angle

__all__ = ['PoseMessageError', 'planar_pose', 'localisation_pose']


class PoseMessageError(ValueError):
    """A pose message that cannot be used; ``reason`` is the counter name for it."""

    def __init__(self, message: str, reason: str = 'bad_localisation') -> None:
        super().__init__(message)
        self.reason = reason


def planar_pose(pose: Any) -> Pose2D:
    """The ``Pose2D`` (m, m, rad in (-pi, pi]) of a ``geometry_msgs/Pose``: its position in the
    plane and the yaw of its (normalised) quaternion; :class:`PoseMessageError` if it is unusable."""
    p, q = pose.position, pose.orientation
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if not (math.isfinite(p.x) and math.isfinite(p.y) and math.isfinite(norm) and norm > 1e-6):
        raise PoseMessageError('pose is not finite or its quaternion is zero')
    x, y, z, w = q.x / norm, q.y / norm, q.z / norm, q.w / norm
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return Pose2D(float(p.x), float(p.y), float(wrap_angle(yaw)))


def localisation_pose(msg: Any, map_frame: str) -> tuple[float, Pose2D]:
    """``(stamp s, pose in map_frame)`` of a ``geometry_msgs/PoseWithCovarianceStamped``;
    :class:`PoseMessageError` with reason ``wrong_frame`` or ``bad_localisation``."""
    if not same_frame(msg.header.frame_id, map_frame):
        raise PoseMessageError(f'localisation pose in {msg.header.frame_id!r}, expected {map_frame!r}',
                               reason='wrong_frame')
    try:
        pose = planar_pose(msg.pose.pose)
    except PoseMessageError as err:
        raise PoseMessageError(f'localisation {err}') from err
    return time_msg_to_sec(msg.header.stamp), pose
