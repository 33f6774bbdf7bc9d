"""Stamps: ``builtin_interfaces/Time`` ⇄ seconds (float) or nanoseconds (int); frame names compared."""
from __future__ import annotations

import math

from builtin_interfaces.msg import Time

__all__ = ['to_time_msg', 'ns_to_time_msg', 'time_msg_to_ns', 'time_msg_to_sec', 'same_frame']

_NS = 1_000_000_000


def ns_to_time_msg(ns: int) -> Time:
    """Integer nanoseconds (>= 0) -> ``Time``."""
    ns = int(ns)
    if ns < 0:
        raise ValueError(f'ROS time cannot be negative ({ns} ns)')
    return Time(sec=ns // _NS, nanosec=ns % _NS)


def to_time_msg(seconds: float) -> Time:
    """Seconds (float, >= 0) -> ``Time``, rounded to the nearest nanosecond."""
    if not math.isfinite(seconds):
        raise ValueError(f'non-finite time {seconds}')
    return ns_to_time_msg(round(seconds * _NS))


def time_msg_to_ns(stamp: Time) -> int:
    """``Time`` -> integer nanoseconds."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def time_msg_to_sec(stamp: Time) -> float:
    """``Time`` -> seconds (float)."""
    return int(stamp.sec) + int(stamp.nanosec) * 1e-9


def same_frame(frame_id: str, expected: str) -> bool:
    """Whether ``frame_id`` names ``expected``: ROS 1 names (``/base_link``) match ROS 2 ones."""
    return frame_id.lstrip('/') == expected.lstrip('/')
