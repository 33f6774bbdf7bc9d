"""``nav_msgs/OccupancyGrid`` ⇄ int8 grids with a :class:`~pedsem_ros.core.grid.GridGeometry`."""
from __future__ import annotations

import array
import math

import numpy as np
import numpy.typing as npt
from builtin_interfaces.msg import Time
from nav_msgs.msg import MapMetaData, OccupancyGrid
from std_msgs.msg import Header

from ..core.arrays import Int8Array
from ..core.geometry import quaternion_to_yaw
from ..core.grid import GridGeometry, probability_to_occupancy

__all__ = ['OccupancyError', 'grid_to_occupancy_msg', 'occupancy_msg_to_grid', 'probability_to_occupancy_msg',
           'geometry_to_metadata', 'metadata_to_geometry']


class OccupancyError(ValueError):
    """An OccupancyGrid is inconsistent or cannot be represented."""


def geometry_to_metadata(geometry: GridGeometry, stamp: Time | None = None) -> MapMetaData:
    info = MapMetaData()
    if stamp is not None:
        info.map_load_time = stamp
    info.resolution = float(geometry.resolution)
    info.width, info.height = geometry.width, geometry.height
    info.origin.position.x = geometry.origin_x
    info.origin.position.y = geometry.origin_y
    info.origin.orientation.w = 1.0
    return info


def metadata_to_geometry(info: MapMetaData, frame_id: str) -> GridGeometry:
    q = info.origin.orientation
    yaw = float(quaternion_to_yaw(np.array([q.x, q.y, q.z, q.w]))) if (q.x or q.y or q.z or q.w) else 0.0
    if abs(yaw) > 1e-6:
        raise OccupancyError(f'rotated grid origins (yaw {yaw:.4f} rad) are not supported')
    try:
        return GridGeometry(float(info.resolution), int(info.width), int(info.height),
                            float(info.origin.position.x), float(info.origin.position.y), frame_id or 'map')
    except ValueError as err:
        raise OccupancyError(f'invalid grid metadata: {err}') from err


def grid_to_occupancy_msg(values: npt.ArrayLike, geometry: GridGeometry, stamp: Time | None = None) -> OccupancyGrid:
    """int8 values ``(height, width)`` (0..100, -1 unknown) -> ``OccupancyGrid`` in ``geometry.frame_id``."""
    values = np.asarray(values)
    if values.shape != geometry.shape:
        raise OccupancyError(f'values of shape {values.shape} do not match the grid {geometry.shape}')
    if values.dtype != np.int8:
        if np.any((values < -1) | (values > 100)):
            raise OccupancyError('occupancy values must lie in -1..100')
        values = values.astype(np.int8)
    msg = OccupancyGrid()
    msg.header = Header(frame_id=geometry.frame_id)
    if stamp is not None:
        msg.header.stamp = stamp
    msg.info = geometry_to_metadata(geometry, stamp)
    # Element-wise assignment of a numpy array is ~300x slower than handing over an array.array.
    msg.data = array.array('b', np.ascontiguousarray(values).tobytes())
    return msg


def probability_to_occupancy_msg(probability: npt.ArrayLike, geometry: GridGeometry, stamp: Time | None = None) -> OccupancyGrid:
    """Probabilities in [0, 1] (NaN unknown) -> ``OccupancyGrid`` of ``round(100 p)``."""
    return grid_to_occupancy_msg(probability_to_occupancy(probability), geometry, stamp)


def occupancy_msg_to_grid(msg: OccupancyGrid) -> tuple[Int8Array, GridGeometry]:
    """``OccupancyGrid`` -> (int8 values ``(height, width)``, geometry)."""
    geometry = metadata_to_geometry(msg.info, msg.header.frame_id)
    data = np.frombuffer(memoryview(msg.data).cast('b'), dtype=np.int8) if len(msg.data) else np.empty(0, np.int8)
    if data.size != geometry.size:
        raise OccupancyError(f'grid data holds {data.size} cells, metadata says {geometry.width}x{geometry.height}')
    if not math.isfinite(msg.info.resolution):
        raise OccupancyError('non-finite resolution')
    return data.reshape(geometry.shape).copy(), geometry
