"""``sensor_msgs/PointCloud2`` ⇄ numpy structured arrays (what sensor_msgs_py would give).

Every ``PointField`` datatype is supported, in both byte orders, with multi-element fields
(``count`` > 1), gaps inside ``point_step`` and padding at the end of each row (``row_step``).
Decoding gives an array that owns its data, with one field per ``PointField`` in the cloud's own
byte order. Pass ``native=True`` to get native byte order. Organised clouds (``height`` > 1) come
back with shape ``(height, width)``, unorganised ones with shape ``(width,)``.
"""
from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from builtin_interfaces.msg import Time
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

from ..core.arrays import FloatArray, RecordArray

__all__ = ['PointCloudError', 'field_tuples', 'fields_to_dtype', 'dtype_to_fields',
           'pointcloud2_to_array', 'array_to_pointcloud2', 'points_xyz']


class PointCloudError(ValueError):
    """A PointCloud2 message is malformed or cannot be represented."""


_DATATYPE_TO_CODE = {
    PointField.INT8: 'i1', PointField.UINT8: 'u1',
    PointField.INT16: 'i2', PointField.UINT16: 'u2',
    PointField.INT32: 'i4', PointField.UINT32: 'u4',
    PointField.FLOAT32: 'f4', PointField.FLOAT64: 'f8',
}
_CODE_TO_DATATYPE = {v: k for k, v in _DATATYPE_TO_CODE.items()}


def field_tuples(fields: Sequence[Any]) -> tuple[tuple[str, int, int, int], ...]:
    """``(name, offset, datatype, count)`` of each ``PointField`` (hashable: a cache key)."""
    if isinstance(fields, tuple) and all(isinstance(f, tuple) for f in fields):
        return fields   # a CDR view's fields are such tuples already
    return tuple((f.name, int(f.offset), int(f.datatype), int(f.count)) for f in fields)


def fields_to_dtype(fields: Sequence[Any], point_step: int, is_bigendian: bool) -> np.dtype[np.void]:
    """Build the structured dtype (with offsets and itemsize ``point_step``) of a cloud's fields."""
    return _fields_to_dtype(field_tuples(fields), int(point_step), bool(is_bigendian))


@functools.lru_cache(maxsize=256)
def _fields_to_dtype(fields: tuple[tuple[str, int, int, int], ...], point_step: int,
                     is_bigendian: bool) -> np.dtype[np.void]:
    """Cached body of :func:`fields_to_dtype` (a stream's clouds all share one layout)."""
    # As messages: building them checks each value's type and range.
    messages = [PointField(name=n, offset=o, datatype=d, count=c) for n, o, d, c in fields]
    order = '>' if is_bigendian else '<'
    names: list[str] = []
    formats: list[np.dtype[Any]] = []
    offsets: list[int] = []
    spans: list[tuple[int, int, str]] = []
    for field in messages:
        code = _DATATYPE_TO_CODE.get(field.datatype)
        if code is None:
            raise PointCloudError(f'field {field.name!r} has unknown datatype {field.datatype}')
        if not field.name:
            raise PointCloudError('a field has an empty name')
        if field.name in names:
            raise PointCloudError(f'field {field.name!r} appears twice')
        count = int(field.count) if field.count > 0 else 1
        fmt = np.dtype(order + code) if count == 1 else np.dtype((order + code, (count,)))
        end = field.offset + fmt.itemsize
        if end > point_step:
            raise PointCloudError(f'field {field.name!r} ends at byte {end}, beyond point_step {point_step}')
        spans.append((field.offset, end, field.name))
        names.append(field.name)
        formats.append(fmt)
        offsets.append(field.offset)
    spans.sort()
    for (_a0, a1, an), (b0, _b1, bn) in zip(spans, spans[1:]):
        if b0 < a1:
            raise PointCloudError(f'fields {an!r} and {bn!r} overlap')
    return np.dtype({'names': names, 'formats': formats, 'offsets': offsets, 'itemsize': point_step})


def dtype_to_fields(dtype: npt.DTypeLike) -> tuple[list[Any], int, bool]:
    """Structured dtype -> (``PointField`` list, point_step, is_bigendian).

    The ``PointField`` objects are cached per dtype and shared between calls: treat them as
    read-only (build a new list to change a cloud's layout).
    """
    fields, point_step, big = _dtype_to_fields(np.dtype(dtype))
    return list(fields), point_step, big


@functools.lru_cache(maxsize=256)
def _dtype_to_fields(dtype: np.dtype[Any]) -> tuple[tuple[Any, ...], int, bool]:
    """Cached body of :func:`dtype_to_fields` (``PointField`` messages, point_step, is_bigendian)."""
    names, layout = dtype.names, dtype.fields
    if names is None or layout is None:
        raise PointCloudError('a structured dtype is required')
    fields = []
    orders = set()
    for name in names:
        sub, offset = layout[name][:2]
        base, shape = (sub.subdtype if sub.subdtype else (sub, ()))
        code = base.kind + str(base.itemsize)
        if code not in _CODE_TO_DATATYPE:
            raise PointCloudError(f'field {name!r} has unsupported type {base}')
        if base.itemsize > 1:
            orders.add('>' if base.byteorder == '>' or (base.byteorder == '=' and np.little_endian is False) else '<')
        count = int(np.prod(shape)) if shape else 1
        fields.append(PointField(name=name, offset=int(offset), datatype=_CODE_TO_DATATYPE[code], count=count))
    if len(orders) > 1:
        raise PointCloudError('all fields must share one byte order')
    return tuple(fields), int(dtype.itemsize), orders == {'>'}


def pointcloud2_to_array(msg: PointCloud2, native: bool = False) -> RecordArray:
    """Decode a cloud into a structured array (see the module docstring for shapes)."""
    dtype = fields_to_dtype(msg.fields, int(msg.point_step), bool(msg.is_bigendian))
    width, height = int(msg.width), int(msg.height)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    if point_step <= 0 and width * height > 0:
        raise PointCloudError('point_step must be positive')
    if row_step < width * point_step:
        raise PointCloudError(f'row_step {row_step} < width {width} x point_step {point_step}')
    buffer = memoryview(msg.data).cast('B') if not isinstance(msg.data, (bytes, bytearray)) else memoryview(msg.data)
    if len(buffer) < row_step * height:
        raise PointCloudError(f'data holds {len(buffer)} bytes, expected {row_step * height} '
                              f'({height} rows of {row_step})')
    if height == 1 and row_step == width * point_step and width:
        points = np.frombuffer(buffer, dtype=dtype, count=width).copy()   # unorganised, unpadded: one copy
    else:
        raw = np.frombuffer(buffer, dtype=np.uint8, count=row_step * height)
        rows = raw.reshape(height, row_step)[:, :width * point_step]
        packed = np.ascontiguousarray(rows).reshape(-1)
        points = packed.view(dtype).copy() if packed.size else np.empty(0, dtype=dtype)
    if native and not points.dtype.isnative:
        points = points.astype(points.dtype.newbyteorder('='))
    return points.reshape(height, width) if height > 1 else points.reshape(width)


def array_to_pointcloud2(points: npt.ArrayLike, frame_id: str = '', stamp: Time | None = None,
                         organised_shape: tuple[int, int] | None = None, is_dense: bool = True) -> PointCloud2:
    """Encode a structured array as a cloud; 2-D arrays (or ``organised_shape``) give organised clouds."""
    points = np.asarray(points)
    if points.dtype.names is None:
        raise PointCloudError('a structured array is required')
    if organised_shape is not None:
        height, width = organised_shape
        if height * width != points.size:
            raise PointCloudError(f'organised shape {organised_shape} does not hold {points.size} points')
    elif points.ndim == 2:
        height, width = points.shape
    else:
        height, width = 1, points.size
    fields, point_step, big = dtype_to_fields(points.dtype)
    msg = PointCloud2()
    msg.header = Header(frame_id=frame_id)
    if stamp is not None:
        msg.header.stamp = stamp
    msg.height, msg.width = int(height), int(width)
    msg.fields = fields
    msg.is_bigendian = big
    msg.point_step = point_step
    msg.row_step = point_step * int(width)
    msg.is_dense = bool(is_dense)
    msg.data = np.ascontiguousarray(points).reshape(-1).tobytes()
    return msg


def points_xyz(points: RecordArray, drop_nonfinite: bool = True) -> FloatArray:
    """``(n, 3)`` float64 array of the ``x, y, z`` fields (rows with NaN/inf dropped by default)."""
    try:
        xyz = np.column_stack([points['x'].ravel(), points['y'].ravel(), points['z'].ravel()]).astype(np.float64)
    except (ValueError, KeyError) as err:
        raise PointCloudError(f'cloud lacks x/y/z fields: {err}') from err
    if drop_nonfinite:
        xyz = xyz[np.all(np.isfinite(xyz), axis=1)]
    return xyz
