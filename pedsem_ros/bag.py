"""Reading and writing bags with the rosbags library and rclpy's serializer (rosbag2_py is not on PyPI).

* :class:`BagWriter` writes rosbag2 bags (mcap by default, or sqlite3) from rclpy message objects.
* :class:`BagReader` reads rosbag2 (mcap, sqlite3) and ROS 1 bags, one or several at once, and
  yields their messages in timestamp order across all topics and bags. Messages of types that
  rclpy knows come back as real rclpy message objects. ROS 1 messages are converted through
  CDR: fields that ROS 2 dropped, such as ``Header.seq``, are ignored. Types that exist only in a
  bag's embedded definitions (for example ``leg_tracker/msg/Person``) come back as rosbags
  dataclasses, decoded from those definitions.
"""
from __future__ import annotations

import array
import dataclasses
import importlib
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore
from rosidl_parser import definition as idl

from .conversions.cdr import type_name

__all__ = ['BagError', 'BagMessage', 'BagWriter', 'BagReader', 'message_class', 'msgtype_of', 'rosbags_to_rclpy']

_ROS2_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class BagError(RuntimeError):
    """A bag cannot be opened, read or written (missing, truncated, corrupt, unsupported)."""


@dataclasses.dataclass(frozen=True)
class BagMessage:
    """One message read from a bag: receive time ``t_ns`` (ns), topic, type name and the message."""

    topic: str
    msgtype: str
    t_ns: int
    msg: Any


_CLASS_CACHE: dict[str, type | None] = {}


def message_class(msgtype: str) -> type | None:
    """``'pkg/msg/Name'`` -> the rclpy message class, or ``None`` if Python does not know the type."""
    if msgtype in _CLASS_CACHE:
        return _CLASS_CACHE[msgtype]
    cls = None
    parts = msgtype.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        try:
            module = importlib.import_module(f'{parts[0]}.msg')
            cls = getattr(module, parts[2], None)
        except ImportError:
            cls = None
    _CLASS_CACHE[msgtype] = cls
    return cls


def msgtype_of(msg: Any) -> str:
    """rclpy message object -> ``'pkg/msg/Name'``."""
    module = type(msg).__module__.split('.')
    if len(module) < 2 or module[1] != 'msg':
        raise BagError(f'{type(msg).__name__} is not a ROS message class')
    return type_name(type(msg))


_ARRAY_CODES = {
    'float': 'f', 'double': 'd', 'int8': 'b', 'uint8': 'B', 'int16': 'h', 'uint16': 'H',
    'int32': 'i', 'uint32': 'I', 'int64': 'q', 'uint64': 'Q', 'octet': 'B', 'char': 'B',
}


def _convert_value(value: Any, slot: Any) -> Any:
    """One field of a rosbags object -> the value an rclpy message field accepts."""
    if isinstance(slot, idl.NamespacedType):
        return rosbags_to_rclpy(value, message_class('/'.join(slot.namespaces + [slot.name])))
    if isinstance(slot, idl.AbstractNestedType):
        inner = slot.value_type
        if isinstance(inner, idl.NamespacedType):
            sub = message_class('/'.join(inner.namespaces + [inner.name]))
            return [rosbags_to_rclpy(v, sub) for v in value]
        if isinstance(inner, idl.BasicType) and inner.typename in _ARRAY_CODES:
            code = _ARRAY_CODES[inner.typename]
            values = np.asarray(value, dtype=np.dtype(code))
            if isinstance(slot, idl.Array):
                return values  # fixed-size arrays are numpy arrays in rclpy
            return array.array(code, values.tobytes())
        return list(value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def rosbags_to_rclpy(obj: Any, cls: type | None) -> Any:
    """Copy a rosbags message object into an instance of the rclpy class ``cls``, field by field.

    Fields that only the ROS 1 definition has (``Header.seq``) are dropped; fields that only the
    ROS 2 definition has (``Marker.texture_resource``) keep their defaults.
    """
    if cls is None:
        return obj
    msg = cls()
    for (name, _), slot in zip(cls.get_fields_and_field_types().items(), cls.SLOT_TYPES):
        if hasattr(obj, name):
            setattr(msg, name, _convert_value(getattr(obj, name), slot))
    return msg


def _qos(latched: bool) -> Qos:
    never = QosTime(sec=0, nsec=0)
    return Qos(
        history=QosHistory.KEEP_LAST, depth=1 if latched else 10,
        reliability=QosReliability.RELIABLE,
        durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        deadline=never, lifespan=never, liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=never, avoid_ros_namespace_conventions=False,
    )


class BagWriter:
    """Write rclpy messages to a new rosbag2 directory.

    Topics are registered on first use with the message's type. Topics named in ``latched``
    are recorded with transient-local QoS, so that players republish them latched.

    ``compression='zstd'`` compresses the storage (mcap chunks, or the sqlite3 file's blobs).
    ``canonical=True`` re-encodes every message with rosbags, which writes zeros into the CDR
    alignment padding. rclpy's serializer leaves those bytes uninitialised, so only a canonical
    writer gives byte-identical bags for identical messages (the simulator needs that for "same
    seed, same bag"). It costs a decode and an encode per message.

    >>> with BagWriter('out_bag') as bag:            # doctest: +SKIP
    ...     bag.write('scan', scan_msg, t_ns)
    """

    def __init__(self, path: str | Path, storage: str = 'mcap', latched: Iterable[str] = (),
                 compression: str | None = None, canonical: bool = False) -> None:
        self.path = Path(path)
        plugins = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
        if storage not in plugins:
            raise BagError(f"storage must be 'mcap' or 'sqlite3', got {storage!r}")
        if compression not in (None, 'zstd'):
            raise BagError(f"compression must be None or 'zstd', got {compression!r}")
        if self.path.exists():
            raise BagError(f'{self.path} already exists; rosbag2 writes a new directory')
        self._writer = Writer(self.path, version=9, storage_plugin=plugins[storage])
        if compression == 'zstd':
            self._writer.set_compression(CompressionMode.STORAGE if storage == 'mcap' else CompressionMode.MESSAGE,
                                         CompressionFormat.ZSTD)
        self._connections: dict[str, Any] = {}
        self._latched = set(latched)
        self._canonical = bool(canonical)
        self.count = 0
        try:
            self._writer.open()
        except WriterError as err:
            raise BagError(f'cannot create bag {self.path}: {err}') from err

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Register ``topic`` with type ``'pkg/msg/Name'`` (done automatically by :meth:`write`)."""
        if topic in self._connections:
            if self._connections[topic].msgtype != msgtype:
                raise BagError(f'topic {topic!r} already has type {self._connections[topic].msgtype}')
            return
        try:
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=_ROS2_TYPESTORE, offered_qos_profiles=[_qos(topic in self._latched)])
        except (WriterError, KeyError) as err:
            raise BagError(f'cannot add topic {topic!r} of type {msgtype}: {err}') from err

    def write(self, topic: str, msg: Any, t_ns: int) -> None:
        """Serialise ``msg`` (an rclpy message) with rclpy's CDR serializer and record it at ``t_ns``."""
        msgtype = msgtype_of(msg)
        if topic not in self._connections:
            self.add_topic(topic, msgtype)
        elif self._connections[topic].msgtype != msgtype:
            raise BagError(f'topic {topic!r} has type {self._connections[topic].msgtype}, got {msgtype}')
        data = serialize_message(msg)
        if self._canonical:
            data = _ROS2_TYPESTORE.serialize_cdr(_ROS2_TYPESTORE.deserialize_cdr(data, msgtype), msgtype)
        self._writer.write(self._connections[topic], int(t_ns), data)
        self.count += 1

    def write_raw(self, topic: str, msgtype: str, data: bytes, t_ns: int) -> None:
        """Record an already CDR-serialised message (what a raw subscription receives)."""
        if topic not in self._connections:
            self.add_topic(topic, msgtype)
        elif self._connections[topic].msgtype != msgtype:
            raise BagError(f'topic {topic!r} has type {self._connections[topic].msgtype}, got {msgtype}')
        self._writer.write(self._connections[topic], int(t_ns), bytes(data))
        self.count += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class BagReader:
    """Read one or several bags (rosbag2 directories or files, ROS 1 ``.bag`` files).

    Use it as a context manager. :meth:`messages` yields :class:`BagMessage` in timestamp order
    across every topic of every bag.
    """

    def __init__(self, paths: str | Path | Sequence[str | Path]) -> None:
        if isinstance(paths, (str, Path)):
            paths = [paths]
        self.paths = [Path(p) for p in paths]
        if not self.paths:
            raise BagError('no bag given')
        for path in self.paths:
            if not path.exists():
                raise BagError(f'bag {path} does not exist')
        self._reader: AnyReader | None = None

    def open(self) -> BagReader:
        try:
            self._reader = AnyReader(self.paths, default_typestore=_ROS2_TYPESTORE)
            self._reader.open()
        except Exception as err:  # noqa: BLE001 - rosbags raises many kinds on a damaged file (even MemoryError)
            self._reader = None
            names = ', '.join(str(p) for p in self.paths)
            raise BagError(f'cannot open bag {names}: {err}') from err
        return self

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def __enter__(self) -> BagReader:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def reader(self) -> AnyReader:
        if self._reader is None:
            raise BagError('the bag reader is not open')
        return self._reader

    @property
    def is_ros1(self) -> bool:
        return bool(self.reader.is2 is False)

    def topics(self) -> dict[str, tuple[str, int]]:
        """``{topic: (msgtype, message count)}`` over all bags."""
        out: dict[str, tuple[str, int]] = {}
        for conn in self.reader.connections:
            msgtype, count = out.get(conn.topic, (conn.msgtype, 0))
            if msgtype != conn.msgtype:
                raise BagError(f'topic {conn.topic!r} has two types across bags: {msgtype} and {conn.msgtype}')
            out[conn.topic] = (msgtype, count + conn.msgcount)
        return out

    @property
    def start_ns(self) -> int:
        """Receive time of the first message, ns."""
        return int(self.reader.start_time)

    @property
    def end_ns(self) -> int:
        """Receive time of the last message, ns (rosbags' ``end_time`` is one past it)."""
        return int(self.reader.end_time) - 1

    def message_count(self, topics: Iterable[str] | None = None) -> int:
        wanted = None if topics is None else set(topics)
        return sum(c.msgcount for c in self.reader.connections if wanted is None or c.topic in wanted)

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 stop_ns: int | None = None, raw: bool | Iterable[str] = False) -> Iterator[BagMessage]:
        """Messages in timestamp order.

        raw: ``True`` yields the serialised bytes (as stored: CDR in a ROS 2 bag) instead of
        message objects, for every topic; a collection of topic names does so for those only.
        """
        reader = self.reader
        wanted = None if topics is None else set(topics)
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not connections:
            return
        raw_topics = {c.topic for c in connections} if raw is True else set(raw or ())
        index = 0
        iterator = reader.messages(connections=connections, start=start_ns, stop=stop_ns)
        while True:
            try:
                conn, t_ns, data = next(iterator)
            except StopIteration:
                return
            except Exception as err:  # noqa: BLE001 - as in open(): any failure of a damaged file
                raise BagError(f'bag is truncated or corrupt after {index} messages: {err}') from err
            index += 1
            if conn.topic in raw_topics:
                yield BagMessage(conn.topic, conn.msgtype, int(t_ns), bytes(data))
                continue
            yield BagMessage(conn.topic, conn.msgtype, int(t_ns), self._decode(conn, bytes(data)))

    def _decode(self, conn: Any, data: bytes) -> Any:
        cls = message_class(conn.msgtype)
        is_ros1 = not hasattr(conn.ext, 'serialization_format')
        try:
            if cls is not None and not is_ros1:
                return deserialize_message(data, cls)
            obj = self.reader.deserialize(data, conn.msgtype)
            if cls is None:
                return obj
            return rosbags_to_rclpy(obj, cls)
        except Exception as err:  # noqa: BLE001 - a corrupt payload can fail anywhere in the decoder
            raise BagError(f'cannot decode a {conn.msgtype} message on {conn.topic!r}: {err}') from err
