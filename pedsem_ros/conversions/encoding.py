"""Codecs for the messages of docs/interfaces.md: detections, tracks, completed tracks, grid layers.

pedsem_ros ships no compiled interface package, so its own data travels as ``PointCloud2``
with named fields. Each encoder takes a structured numpy array of the dtype below. Each decoder
checks that every required field is present with its type (extra fields are ignored) and
returns a packed array of that dtype. A message that does not match raises :class:`EncodingError`.
The dtypes themselves live in :mod:`pedsem_ros.core.records` (re-exported here).
"""
from __future__ import annotations

import functools
import math
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt
from builtin_interfaces.msg import Time as TimeMsg
from sensor_msgs.msg import PointCloud2

from ..core.arrays import FloatArray, RecordArray
from ..core.grid import GridGeometry, GridMap
from ..core.records import (
    CAMERA_NO_VERDICT,
    CAMERA_REJECTED,
    CAMERA_VERIFIED,
    DETECTION_DTYPE,
    GROUND_TRUTH_DTYPE,
    TRACK_CONFIRMED,
    TRACK_DTYPE,
    TRACK_ENDED,
    TRACK_TENTATIVE,
)
from ..core.tracks import COMPLETED_TRACK_DTYPE
from .cdr import CdrError, Time, encode_pointcloud2
from .pointcloud import PointCloudError, array_to_pointcloud2, dtype_to_fields, field_tuples, pointcloud2_to_array

__all__ = [
    'EncodingError', 'DETECTION_DTYPE', 'TRACK_DTYPE', 'COMPLETED_TRACK_DTYPE', 'GROUND_TRUTH_DTYPE',
    'TRACK_TENTATIVE', 'TRACK_CONFIRMED', 'TRACK_ENDED',
    'CAMERA_NO_VERDICT', 'CAMERA_REJECTED', 'CAMERA_VERIFIED',
    'encode_detections', 'decode_detections', 'encode_tracks', 'decode_tracks',
    'encode_completed_tracks', 'decode_completed_tracks', 'encode_ground_truth', 'decode_ground_truth',
    'encode_grid_layers', 'decode_grid_layers',
]


class EncodingError(ValueError):
    """A message does not follow the encoding of docs/interfaces.md."""


#: What the encoders return: a message, or with ``serialized=True`` the CDR bytes a publisher sends
#: as they are (no Python message object is built; ``Publisher.publish`` takes either).
Encoded: TypeAlias = PointCloud2 | bytes


@functools.lru_cache(maxsize=16)
def _cdr_layout(dtype: np.dtype[np.void]) -> tuple[tuple[tuple[str, int, int, int], ...], int]:
    fields, point_step, _ = dtype_to_fields(dtype)
    return field_tuples(fields), point_step


def _names(dtype: np.dtype[Any]) -> tuple[str, ...]:
    """Field names of a structured dtype (none for a plain one)."""
    return dtype.names or ()


def _field_type(dtype: np.dtype[Any], name: str) -> np.dtype[Any]:
    """The type of field ``name`` of a structured dtype that has it."""
    fields = dtype.fields
    assert fields is not None
    return fields[name][0]


def _encode(rows: npt.ArrayLike, dtype: np.dtype[np.void], frame_id: str, stamp: TimeMsg | None,
            serialized: bool = False) -> Encoded:
    points = np.asarray(rows)
    if points.dtype != dtype:
        try:
            packed = np.zeros(points.shape, dtype=dtype)
            for name in _names(dtype):
                packed[name] = points[name]
        except (ValueError, KeyError) as err:
            raise EncodingError(f'cannot encode array with fields {points.dtype.names}: {err}') from err
        points = packed
    if serialized:
        fields, point_step = _cdr_layout(dtype)
        try:
            return encode_pointcloud2(fields, point_step, points.reshape(-1), frame_id,
                                      stamp if stamp is not None else Time(0, 0))
        except CdrError as err:
            raise EncodingError(str(err)) from err
    return array_to_pointcloud2(points.reshape(-1), frame_id=frame_id, stamp=stamp)


def _decode(msg: PointCloud2, dtype: np.dtype[np.void], what: str) -> RecordArray:
    try:
        cloud = pointcloud2_to_array(msg, native=True).reshape(-1)
    except PointCloudError as err:
        raise EncodingError(f'{what}: {err}') from err
    if cloud.dtype == dtype:   # laid out as this package encodes it
        return cloud
    names = set(cloud.dtype.names or ())
    out = np.empty(cloud.shape, dtype=dtype)
    for name in _names(dtype):
        if name not in names:
            raise EncodingError(f'{what}: field {name!r} is missing (fields: {sorted(names)})')
        have = _field_type(cloud.dtype, name)
        want = _field_type(dtype, name)
        if have.kind != want.kind or have.itemsize != want.itemsize:
            raise EncodingError(f'{what}: field {name!r} is {have}, expected {want}')
        out[name] = cloud[name]
    return out


def encode_detections(detections: npt.ArrayLike, frame_id: str = 'base_link', stamp: TimeMsg | None = None,
                      serialized: bool = False) -> Encoded:
    """Detections (:data:`DETECTION_DTYPE`) -> ``PointCloud2`` (CDR bytes with ``serialized``)."""
    return _encode(detections, DETECTION_DTYPE, frame_id, stamp, serialized)


def decode_detections(msg: PointCloud2) -> RecordArray:
    """``PointCloud2`` -> detections (:data:`DETECTION_DTYPE`)."""
    return _decode(msg, DETECTION_DTYPE, 'detections')


def encode_tracks(tracks: npt.ArrayLike, frame_id: str = 'odom', stamp: TimeMsg | None = None,
                  serialized: bool = False) -> Encoded:
    """Tracked pedestrians (:data:`TRACK_DTYPE`) -> ``PointCloud2`` (CDR bytes with ``serialized``)."""
    return _encode(tracks, TRACK_DTYPE, frame_id, stamp, serialized)


def decode_tracks(msg: PointCloud2) -> RecordArray:
    """``PointCloud2`` -> tracked pedestrians (:data:`TRACK_DTYPE`)."""
    return _decode(msg, TRACK_DTYPE, 'tracked pedestrians')


def encode_completed_tracks(points: npt.ArrayLike, frame_id: str = 'map', stamp: TimeMsg | None = None,
                            serialized: bool = False) -> Encoded:
    """Completed-track rows (:data:`COMPLETED_TRACK_DTYPE`, grouped by track) -> ``PointCloud2``
    (CDR bytes with ``serialized``)."""
    return _encode(points, COMPLETED_TRACK_DTYPE, frame_id, stamp, serialized)


def decode_completed_tracks(msg: PointCloud2) -> RecordArray:
    """``PointCloud2`` -> completed-track rows (:data:`COMPLETED_TRACK_DTYPE`)."""
    return _decode(msg, COMPLETED_TRACK_DTYPE, 'completed tracks')


def encode_ground_truth(people: npt.ArrayLike, frame_id: str = 'map', stamp: TimeMsg | None = None,
                        serialized: bool = False) -> Encoded:
    """Ground-truth people (:data:`GROUND_TRUTH_DTYPE`) -> ``PointCloud2`` (CDR bytes with ``serialized``)."""
    return _encode(people, GROUND_TRUTH_DTYPE, frame_id, stamp, serialized)


def decode_ground_truth(msg: PointCloud2) -> RecordArray:
    """``PointCloud2`` -> ground-truth people (:data:`GROUND_TRUTH_DTYPE`)."""
    return _decode(msg, GROUND_TRUTH_DTYPE, 'ground truth')


_RESERVED = ('x', 'y', 'z')


def encode_grid_layers(grid: GridMap, layer_names: list[str] | None = None, stamp: TimeMsg | None = None) -> PointCloud2:
    """A :class:`GridMap` -> organised ``PointCloud2`` (float64 cell centres, float32 layers)."""
    g = grid.geometry
    if g.width < 2 or g.height < 2:
        raise EncodingError(f'grid layers need at least 2x2 cells, grid is {g.width}x{g.height}')
    names = list(grid.layer_names if layer_names is None else layer_names)
    if not names:
        raise EncodingError('no layers to encode')
    for name in names:
        if name in _RESERVED:
            raise EncodingError(f'layer name {name!r} is reserved for coordinates')
        grid[name]  # raises KeyError with the available names
    dtype = np.dtype([('x', '<f8'), ('y', '<f8'), ('z', '<f4')] + [(n, '<f4') for n in names])
    cloud = np.zeros(g.shape, dtype=dtype)
    cx, cy = g.cell_centres()
    cloud['x'] = cx
    cloud['y'] = cy
    for name in names:
        cloud[name] = grid[name]
    return array_to_pointcloud2(cloud, frame_id=g.frame_id, stamp=stamp, is_dense=False)


def decode_grid_layers(msg: PointCloud2, required: list[str] | tuple[str, ...] = ()) -> GridMap:
    """Organised ``PointCloud2`` -> :class:`GridMap` with every float32 field except x/y/z."""
    try:
        cloud = pointcloud2_to_array(msg, native=True)
    except PointCloudError as err:
        raise EncodingError(f'grid layers: {err}') from err
    if cloud.ndim != 2 or cloud.shape[0] < 2 or cloud.shape[1] < 2:
        raise EncodingError(f'grid layers must be an organised cloud of at least 2x2, got shape {cloud.shape}')
    for name, kind in (('x', 'f8'), ('y', 'f8')):
        if name not in (cloud.dtype.names or ()):
            raise EncodingError(f'grid layers: field {name!r} is missing')
        if _field_type(cloud.dtype, name) != np.dtype(kind):
            raise EncodingError(f'grid layers: field {name!r} must be float64')
    x0, y0 = float(cloud['x'][0, 0]), float(cloud['y'][0, 0])
    resolution = round(float(cloud['x'][0, 1]) - x0, 9)
    resolution_y = round(float(cloud['y'][1, 0]) - y0, 9)
    if not (resolution > 0 and math.isclose(resolution, resolution_y, rel_tol=1e-9, abs_tol=1e-9)):
        raise EncodingError(f'grid layers: cell spacing is not square and positive ({resolution}, {resolution_y})')
    geometry = GridGeometry(resolution, cloud.shape[1], cloud.shape[0], x0 - 0.5 * resolution,
                            y0 - 0.5 * resolution, msg.header.frame_id or 'map')
    expected_x, expected_y = geometry.cell_centres()
    x_error: FloatArray = np.abs(expected_x - cloud['x'])
    y_error: FloatArray = np.abs(expected_y - cloud['y'])
    if np.max(x_error) > 1e-6 * max(1.0, resolution) or np.max(y_error) > 1e-6 * max(1.0, resolution):
        raise EncodingError('grid layers: cell centres do not form a regular grid')
    grid = GridMap(geometry)
    for name in _names(cloud.dtype):
        if name in _RESERVED:
            continue
        if _field_type(cloud.dtype, name) != np.dtype('f4'):
            raise EncodingError(f'grid layers: layer {name!r} must be float32')
        grid[name] = cloud[name]
    for name in required:
        if name not in grid:
            raise EncodingError(f'grid layers: required layer {name!r} is missing (have {grid.layer_names})')
    return grid
