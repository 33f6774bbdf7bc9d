"""CDR bytes ⇄ the hot messages of the graph, without rclpy's Python message objects.

rclpy turns every received message into Python objects, field by field: about 145 us for a
``nav_msgs/Odometry`` and 90 us for a small ``PointCloud2`` on the 2-core development machine,
where taking the bytes themselves costs about 20 us (``bench/bench_message_codecs.py``). The
graph receives odometry at 50 Hz in two nodes and passes every detection and track message on
as a ``PointCloud2``, so these conversions are a large share of a replay.

:func:`decode_pointcloud2`, :func:`decode_odometry`, :func:`decode_pose_with_covariance_stamped`,
and the detector's inputs :func:`decode_laserscan`, :func:`decode_compressed_image` and
:func:`decode_camera_info` read the serialized bytes (plain CDR, either byte order) into light,
read-only *views*: named tuples with the field names of the ROS message
(``msg.header.stamp.sec``, ``msg.pose.pose.position.x``, ``msg.fields[i].datatype`` ...), so code
written for the message objects reads them unchanged. Covariances, a scan's ranges and a
camera's matrices are numpy arrays, read-only views of the received bytes; a cloud's or an
image's ``data`` is a ``memoryview`` of them. :func:`encode_pointcloud2` writes a structured array
straight to the bytes a ``PointCloud2`` publisher sends.

A payload in another encapsulation (XCDR2, parameter lists) raises :class:`CdrUnsupported`:
the caller falls back to rclpy's deserialisation. Malformed bytes raise :class:`CdrError`.
The layout is checked against rclpy's own serialisation in ``test/test_conversions_cdr.py``.
"""
from __future__ import annotations

import functools
import struct
from collections.abc import Callable
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from ..core.arrays import Float32Array, FloatArray, RecordArray

__all__ = ['CdrError', 'CdrUnsupported', 'Time', 'Header', 'PointField', 'PointCloud2', 'Point', 'Quaternion',
           'Pose', 'PoseWithCovariance', 'Vector3', 'Twist', 'TwistWithCovariance', 'Odometry',
           'PoseWithCovarianceStamped', 'LaserScan', 'CompressedImage', 'RegionOfInterest', 'CameraInfo',
           'decode_pointcloud2', 'decode_odometry', 'decode_pose_with_covariance_stamped', 'decode_laserscan',
           'decode_compressed_image', 'decode_camera_info', 'encode_pointcloud2', 'encode_clock', 'encode_tf_message',
           'DECODERS',
           'type_name', 'view_reader']


class CdrError(ValueError):
    """The bytes are not a well-formed serialized message of the expected type."""


class CdrUnsupported(CdrError):
    """The payload uses an encapsulation this module does not read (decode it with rclpy)."""


class Time(NamedTuple):
    sec: int
    nanosec: int


class Header(NamedTuple):
    stamp: Time
    frame_id: str


class PointField(NamedTuple):
    name: str
    offset: int
    datatype: int
    count: int  # type: ignore[assignment]  # the message's field name; it shadows tuple.count on purpose


class PointCloud2(NamedTuple):
    header: Header
    height: int
    width: int
    fields: tuple[PointField, ...]
    is_bigendian: bool
    point_step: int
    row_step: int
    data: memoryview
    is_dense: bool


class Point(NamedTuple):
    x: float
    y: float
    z: float


class Quaternion(NamedTuple):
    x: float
    y: float
    z: float
    w: float


class Pose(NamedTuple):
    position: Point
    orientation: Quaternion


class PoseWithCovariance(NamedTuple):
    pose: Pose
    covariance: FloatArray   # (36,), row-major 6x6, read-only, shares the bytes


class Vector3(NamedTuple):
    x: float
    y: float
    z: float


class Twist(NamedTuple):
    linear: Vector3
    angular: Vector3


class TwistWithCovariance(NamedTuple):
    twist: Twist
    covariance: FloatArray   # (36,), row-major 6x6, read-only, shares the bytes


class Odometry(NamedTuple):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


class PoseWithCovarianceStamped(NamedTuple):
    header: Header
    pose: PoseWithCovariance


class LaserScan(NamedTuple):
    header: Header
    angle_min: float
    angle_max: float
    angle_increment: float
    time_increment: float
    scan_time: float
    range_min: float
    range_max: float
    ranges: Float32Array       # read-only, shares the bytes
    intensities: Float32Array


class CompressedImage(NamedTuple):
    header: Header
    format: str
    data: memoryview


class RegionOfInterest(NamedTuple):
    x_offset: int
    y_offset: int
    height: int
    width: int
    do_rectify: bool


class CameraInfo(NamedTuple):
    header: Header
    height: int
    width: int
    distortion_model: str
    d: FloatArray
    k: FloatArray
    r: FloatArray
    p: FloatArray
    binning_x: int
    binning_y: int
    roi: RegionOfInterest


_CDR_BE, _CDR_LE = b'\x00\x00', b'\x00\x01'
# Byte order -> compiled formats.
_U32 = {'<': struct.Struct('<I'), '>': struct.Struct('>I')}
_STAMP = {'<': struct.Struct('<iI'), '>': struct.Struct('>iI')}
_HEIGHT_WIDTH = {'<': struct.Struct('<II'), '>': struct.Struct('>II')}   # a cloud's or an image's size
_FIELD_TAIL = {'<': struct.Struct('<IB3xI'), '>': struct.Struct('>IB3xI')}  # offset, datatype, count
_STEPS = {'<': struct.Struct('<III'), '>': struct.Struct('>III')}        # point_step, row_step, n data
_POSE = {'<': struct.Struct('<7d'), '>': struct.Struct('>7d')}     # position, orientation
_TWIST = {'<': struct.Struct('<6d'), '>': struct.Struct('>6d')}    # linear, angular
_SCAN_GEOMETRY = {'<': struct.Struct('<7f'), '>': struct.Struct('>7f')}    # angle_min .. range_max
_CAMERA_TAIL = {'<': struct.Struct('<6I?'), '>': struct.Struct('>6I?')}    # binning x y, roi


_ByteOrder = Literal['<', '>']


class _Reader:
    """A cursor over CDR bytes; alignment is relative to the end of the 4-byte encapsulation."""

    __slots__ = ('buf', 'pos', 'order')
    order: _ByteOrder

    def __init__(self, data: bytes | memoryview) -> None:
        buf = memoryview(data).cast('B') if not isinstance(data, bytes) else memoryview(data)
        if len(buf) < 4:
            raise CdrError(f'{len(buf)} bytes: too short for a CDR payload')
        kind = bytes(buf[:2])
        if kind == _CDR_LE:
            self.order = '<'
        elif kind == _CDR_BE:
            self.order = '>'
        else:
            raise CdrUnsupported(f'encapsulation {kind.hex()} is not plain CDR')
        self.buf = buf
        self.pos = 4

    def unpack(self, fmt: dict[str, struct.Struct], align: int) -> tuple[Any, ...]:
        self.pos += -(self.pos - 4) % align
        s = fmt[self.order]
        try:
            values = s.unpack_from(self.buf, self.pos)
        except struct.error as err:
            raise CdrError(f'truncated at byte {self.pos}: {err}') from None
        self.pos += s.size
        return values

    def string(self) -> str:
        (n,) = self.unpack(_U32, 4)
        end = self.pos + n
        if n < 1 or end > len(self.buf) or self.buf[end - 1] != 0:
            raise CdrError(f'bad string of length {n} at byte {self.pos}')
        try:
            text = bytes(self.buf[self.pos:end - 1]).decode('utf-8')
        except UnicodeDecodeError as err:
            raise CdrError(f'string at byte {self.pos} is not UTF-8: {err}') from None
        self.pos = end
        return text

    def octets(self, n: int) -> memoryview:
        end = self.pos + n
        if end > len(self.buf):
            raise CdrError(f'{n} bytes announced at byte {self.pos}, {len(self.buf) - self.pos} present')
        view = self.buf[self.pos:end]
        self.pos = end
        return view

    def array(self, kind: str, size: int) -> npt.NDArray[Any]:
        """A ``sequence<kind>`` (``'f'`` float32, ``'d'`` float64) at the cursor, as a read-only array."""
        (n,) = self.unpack(_U32, 4)
        return self.fixed(kind, size, n)

    def fixed(self, kind: str, size: int, n: int) -> npt.NDArray[Any]:
        """``n`` elements of ``kind`` (``size`` bytes each) at the cursor, as a read-only view of the bytes."""
        if n:  # the elements are aligned to their size (no elements, no padding)
            self.pos += -(self.pos - 4) % size
        end = self.pos + n * size
        if end > len(self.buf):
            raise CdrError(f'{n} elements announced at byte {self.pos}, {len(self.buf) - self.pos} bytes present')
        values = np.frombuffer(self.buf, dtype=np.dtype(kind).newbyteorder(self.order), count=n, offset=self.pos)
        self.pos = end
        return values

    def header(self) -> Header:
        sec, nanosec = self.unpack(_STAMP, 4)
        return Header(Time(sec, nanosec), self.string())


def _pose_with_covariance(r: _Reader) -> PoseWithCovariance:
    """The ``PoseWithCovariance`` at the cursor (the covariance a view of the bytes)."""
    v = r.unpack(_POSE, 8)
    pose = Pose(Point(v[0], v[1], v[2]), Quaternion(v[3], v[4], v[5], v[6]))
    return PoseWithCovariance(pose, r.fixed('d', 8, 36))


def _point_fields(r: _Reader) -> tuple[PointField, ...]:
    """The ``fields`` sequence at the cursor; a layout seen recently is matched byte for byte, not parsed."""
    start = r.pos   # 4-aligned: the sequence's bytes do not depend on where it starts
    for order, blob, fields in _RECENT_LAYOUTS:
        if order == r.order and r.buf[start:start + len(blob)] == blob:
            r.pos = start + len(blob)
            return fields
    (n_fields,) = r.unpack(_U32, 4)
    if n_fields > len(r.buf):
        raise CdrError(f'{n_fields} point fields announced in {len(r.buf)} bytes')
    parsed = []
    for _ in range(n_fields):
        name = r.string()
        offset, datatype, count = r.unpack(_FIELD_TAIL, 4)
        parsed.append(PointField(name, offset, datatype, count))
    fields = tuple(parsed)
    _RECENT_LAYOUTS.insert(0, (r.order, bytes(r.buf[start:r.pos]), fields))
    del _RECENT_LAYOUTS[_MAX_LAYOUTS:]
    return fields


#: (byte order, bytes, fields) of the point layouts decoded last; a stream's clouds share one layout.
_RECENT_LAYOUTS: list[tuple[str, bytes, tuple[PointField, ...]]] = []
_MAX_LAYOUTS = 8


def decode_pointcloud2(data: bytes | memoryview) -> PointCloud2:
    """Serialized ``sensor_msgs/PointCloud2`` -> :class:`PointCloud2` view (``data`` shares the bytes)."""
    r = _Reader(data)
    header = r.header()
    height, width = r.unpack(_HEIGHT_WIDTH, 4)
    fields = _point_fields(r)
    (big,) = r.octets(1)
    point_step, row_step, n_data = r.unpack(_STEPS, 4)
    payload = r.octets(n_data)
    (dense,) = r.octets(1)
    return PointCloud2(header, height, width, fields, bool(big), point_step, row_step, payload, bool(dense))


def decode_odometry(data: bytes | memoryview) -> Odometry:
    """Serialized ``nav_msgs/Odometry`` -> :class:`Odometry` view."""
    r = _Reader(data)
    header = r.header()
    child = r.string()
    pose = _pose_with_covariance(r)
    v = r.unpack(_TWIST, 8)
    twist = Twist(Vector3(v[0], v[1], v[2]), Vector3(v[3], v[4], v[5]))
    return Odometry(header, child, pose, TwistWithCovariance(twist, r.fixed('d', 8, 36)))


def decode_pose_with_covariance_stamped(data: bytes | memoryview) -> PoseWithCovarianceStamped:
    """Serialized ``geometry_msgs/PoseWithCovarianceStamped`` -> :class:`PoseWithCovarianceStamped` view."""
    r = _Reader(data)
    header = r.header()
    return PoseWithCovarianceStamped(header, _pose_with_covariance(r))


def decode_laserscan(data: bytes | memoryview) -> LaserScan:
    """Serialized ``sensor_msgs/LaserScan`` -> :class:`LaserScan` view (``ranges`` share the bytes)."""
    r = _Reader(data)
    header = r.header()
    angle_min, angle_max, angle_increment, time_increment, scan_time, range_min, range_max = r.unpack(_SCAN_GEOMETRY, 4)
    ranges = r.array('f', 4)
    intensities = r.array('f', 4)
    return LaserScan(header, angle_min, angle_max, angle_increment, time_increment, scan_time, range_min, range_max,
                     ranges, intensities)


def decode_compressed_image(data: bytes | memoryview) -> CompressedImage:
    """Serialized ``sensor_msgs/CompressedImage`` -> :class:`CompressedImage` view (``data`` shares the bytes)."""
    r = _Reader(data)
    header = r.header()
    fmt = r.string()
    (n,) = r.unpack(_U32, 4)
    return CompressedImage(header, fmt, r.octets(n))


def decode_camera_info(data: bytes | memoryview) -> CameraInfo:
    """Serialized ``sensor_msgs/CameraInfo`` -> :class:`CameraInfo` view."""
    r = _Reader(data)
    header = r.header()
    height, width = r.unpack(_HEIGHT_WIDTH, 4)
    model = r.string()
    d = r.array('d', 8)
    m = r.fixed('d', 8, 30)   # k, r, p
    bx, by, x0, y0, h, w, rectify = r.unpack(_CAMERA_TAIL, 4)
    return CameraInfo(header, height, width, model, d, m[:9], m[9:18], m[18:], bx, by,
                      RegionOfInterest(x0, y0, h, w, bool(rectify)))


#: ROS type name -> decoder of its serialized bytes into a view.
DECODERS = {
    'sensor_msgs/msg/LaserScan': decode_laserscan,
    'sensor_msgs/msg/CompressedImage': decode_compressed_image,
    'sensor_msgs/msg/CameraInfo': decode_camera_info,
    'sensor_msgs/msg/PointCloud2': decode_pointcloud2,
    'nav_msgs/msg/Odometry': decode_odometry,
    'geometry_msgs/msg/PoseWithCovarianceStamped': decode_pose_with_covariance_stamped,
}


def type_name(msg_type: type) -> str:
    """``'pkg/msg/Name'`` of a generated ROS message class."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


def view_reader(msg_type: type, deserialize: Callable[[bytes, type], Any]) -> Callable[[bytes], Any] | None:
    """``read(bytes)``: a view for plain CDR, ``deserialize(bytes, msg_type)`` for other encapsulations.

    ``deserialize`` is rclpy's ``deserialize_message`` (passed in: this module never imports
    rclpy). None when this module has no view of ``msg_type``. ``read`` raises
    :class:`CdrError` for bytes that are not a ``msg_type``.
    """
    decode = DECODERS.get(type_name(msg_type))
    if decode is None:
        return None

    def read(data: bytes) -> Any:
        try:
            return decode(data)
        except CdrUnsupported:
            return deserialize(data, msg_type)
    return read


# ---- encoding ------------------------------------------------------------------------------------
def _string(text: str, pos: int) -> bytes:
    """A CDR string (length with the NUL, bytes, NUL) written at ``pos``, with its alignment padding."""
    raw = text.encode('utf-8') + b'\x00'
    return b'\x00' * (-pos % 4) + struct.pack('<I', len(raw)) + raw


_CLOCK = struct.Struct('<2s2xiI')


def encode_clock(t_ns: int) -> bytes:
    """Little-endian CDR bytes of a ``rosgraph_msgs/Clock`` at ``t_ns`` (integer ns, >= 0)."""
    t_ns = int(t_ns)
    if t_ns < 0:
        raise CdrError(f'ROS time cannot be negative ({t_ns} ns)')
    return _CLOCK.pack(_CDR_LE, t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def encode_tf_message(transforms: list[tuple[int, int, str, str, tuple[float, ...], tuple[float, ...]]]) -> bytes:
    """Little-endian CDR bytes of a ``tf2_msgs/TFMessage``: one ``TransformStamped`` per
    ``(sec, nanosec, frame_id, child_frame_id, (x, y, z) m, quaternion (x, y, z, w))``."""
    body = bytearray(struct.pack('<I', len(transforms)))
    for sec, nanosec, frame_id, child_frame_id, xyz, q in transforms:
        body += b'\x00' * (-len(body) % 4) + struct.pack('<iI', int(sec), int(nanosec))
        body += _string(frame_id, len(body))
        body += _string(child_frame_id, len(body))
        body += b'\x00' * (-len(body) % 8) + struct.pack('<7d', *xyz, *q)
    return _CDR_LE + b'\x00\x00' + bytes(body)


@functools.lru_cache(maxsize=64)
def _fields_blob(fields: tuple[tuple[str, int, int, int], ...]) -> bytes:
    """The little-endian ``fields`` sequence, from a 4-aligned position (its bytes do not depend on it)."""
    out = bytearray(struct.pack('<I', len(fields)))
    for name, offset, datatype, count in fields:
        out += _string(name, len(out))
        out += b'\x00' * (-len(out) % 4) + struct.pack('<IB3xI', offset, datatype, count)
    return bytes(out)


def encode_pointcloud2(fields: tuple[tuple[str, int, int, int], ...], point_step: int, points: RecordArray,
                       frame_id: str, stamp: Any, is_dense: bool = True) -> bytes:
    """Little-endian CDR bytes of an unorganised ``PointCloud2`` holding ``points``.

    Args:
        fields: ``(name, offset, datatype, count)`` per field, as in the message.
        point_step: bytes per point; ``points`` must be an array of that itemsize.
        frame_id, stamp: the header (``stamp`` has ``sec`` and ``nanosec``).
    """
    points = np.ascontiguousarray(points)
    if points.dtype.itemsize != point_step:
        raise CdrError(f'points have itemsize {points.dtype.itemsize}, point_step is {point_step}')
    height, width = 1, int(points.size)
    out = bytearray(_CDR_LE + b'\x00\x00')
    out += struct.pack('<iI', int(stamp.sec), int(stamp.nanosec))
    out += _string(frame_id, len(out) - 4)
    out += b'\x00' * (-(len(out) - 4) % 4) + struct.pack('<II', height, width)
    out += _fields_blob(fields)
    out += struct.pack('<B', 0)   # is_bigendian
    out += b'\x00' * (-(len(out) - 4) % 4) + struct.pack('<III', point_step, point_step * width, point_step * width)
    out += points.tobytes()
    out += struct.pack('<B', 1 if is_dense else 0)
    return bytes(out)
