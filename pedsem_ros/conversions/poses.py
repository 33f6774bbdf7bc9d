"""``geometry_msgs`` poses as planar poses (x, y, yaw), checked.

Works on rclpy messages and on the CDR views of :mod:`pedsem_ros.conversions.cdr` alike (only
the fields ``position.x/y`` and ``orientation.x/y/z/w`` are read).
"""
from __future__ import annotations

import math
from typing import Any

from pedsem_ros.core.geometry import Pose2D, wrap_angle

__all__ = ['PoseMessageError', 'planar_pose']


class PoseMessageError(ValueError):
    """A pose whose position is not finite or whose quaternion is zero or not finite."""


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
