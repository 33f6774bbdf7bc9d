"""Small builders for ``visualization_msgs/MarkerArray`` displays (RViz, Foxglove)."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from ..core.geometry import yaw_to_quaternion

__all__ = ['delete_all', 'sphere_list', 'arrows', 'cylinders', 'texts', 'color']


def color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _header(frame_id: str, stamp: Time | None) -> Header:
    header = Header(frame_id=frame_id)
    if stamp is not None:
        header.stamp = stamp
    return header


def delete_all(frame_id: str, stamp: Time | None = None, ns: str = '') -> Marker:
    """A DELETEALL marker: put it first in an array to replace the previous display."""
    marker = Marker(header=_header(frame_id, stamp), ns=ns, action=Marker.DELETEALL)
    return marker


def sphere_list(points: npt.ArrayLike, frame_id: str, stamp: Time | None = None, ns: str = 'points',
                marker_id: int = 0, scale: float = 0.3, rgba: Sequence[float] = (1.0, 0.3, 0.0, 0.9)) -> Marker:
    """One SPHERE_LIST marker for ``(n, 2|3)`` points (m)."""
    marker = Marker(header=_header(frame_id, stamp), ns=ns, id=marker_id, type=Marker.SPHERE_LIST,
                    action=Marker.ADD)
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = marker.scale.z = float(scale)
    marker.color = color(*rgba)
    pts = np.asarray(points, dtype=np.float64)
    pts = pts.reshape(pts.shape[0], -1) if pts.size else np.zeros((0, 2))   # no points: an empty marker
    marker.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2]) if pts.shape[1] > 2 else 0.0) for p in pts]
    return marker


def arrows(positions: npt.ArrayLike, angles: npt.ArrayLike, lengths: npt.ArrayLike, frame_id: str,
           stamp: Time | None = None, ns: str = 'arrows', rgba: Sequence[float] = (1.0, 0.0, 0.0, 0.9), width: float = 0.1,
           first_id: int = 0) -> list[Marker]:
    """ARROW markers at ``(n, 2)`` positions pointing along ``angles`` (rad), ``lengths`` in m."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    angles = np.asarray(angles, dtype=np.float64).reshape(-1)
    lengths = np.broadcast_to(np.asarray(lengths, dtype=np.float64), angles.shape)
    quats = yaw_to_quaternion(angles)
    out = []
    for i, ((x, y), q, length) in enumerate(zip(positions, quats, lengths)):
        m = Marker(header=_header(frame_id, stamp), ns=ns, id=first_id + i, type=Marker.ARROW, action=Marker.ADD)
        m.pose.position.x, m.pose.position.y = float(x), float(y)
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = (float(v) for v in q)
        m.scale.x, m.scale.y, m.scale.z = max(float(length), 1e-3), width, width
        m.color = color(*rgba)
        out.append(m)
    return out


def cylinders(positions: npt.ArrayLike, diameters: npt.ArrayLike, frame_id: str, stamp: Time | None = None,
              ns: str = 'objects', height: float = 1.0, rgba: Sequence[float] = (0.0, 0.6, 1.0, 0.6), first_id: int = 0) -> list[Marker]:
    """CYLINDER markers (e.g. entrance/exit objects), diameters in m."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    diameters = np.broadcast_to(np.asarray(diameters, dtype=np.float64), (len(positions),))
    out = []
    for i, ((x, y), d) in enumerate(zip(positions, diameters)):
        m = Marker(header=_header(frame_id, stamp), ns=ns, id=first_id + i, type=Marker.CYLINDER, action=Marker.ADD)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = float(x), float(y), 0.5 * height
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = max(float(d), 1e-3)
        m.scale.z = height
        m.color = color(*rgba)
        out.append(m)
    return out


def texts(positions: npt.ArrayLike, labels: Sequence[str], frame_id: str, stamp: Time | None = None,
          ns: str = 'labels', size: float = 0.5, z: float = 1.5, first_id: int = 0) -> list[Marker]:
    """TEXT_VIEW_FACING markers."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    out = []
    for i, ((x, y), label) in enumerate(zip(positions, labels)):
        m = Marker(header=_header(frame_id, stamp), ns=ns, id=first_id + i, type=Marker.TEXT_VIEW_FACING,
                   action=Marker.ADD, text=str(label))
        m.pose.position.x, m.pose.position.y, m.pose.position.z = float(x), float(y), z
        m.pose.orientation.w = 1.0
        m.scale.z = size
        m.color = color(1.0, 1.0, 1.0, 1.0)
        out.append(m)
    return out


def marker_array(markers: Sequence[Marker], frame_id: str, stamp: Time | None = None, replace: bool = True) -> MarkerArray:
    """Wrap markers in an array, led by a DELETEALL when ``replace`` is set."""
    array = MarkerArray()
    array.markers = ([delete_all(frame_id, stamp)] if replace else []) + list(markers)
    return array
