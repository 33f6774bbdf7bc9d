"""Stamp-ordered release of messages from several sources (laser, LIDAR, camera detections).

Messages from sensors with different latencies arrive out of stamp order: a LIDAR revolution is
stamped when it starts and published after it ends, so its detections can arrive after those of
a laser scan stamped later. :class:`ReorderBuffer` holds each message until the stream itself
shows that nothing older can still come: until a message stamped at least ``window`` seconds
later has arrived. Messages then leave in stamp order. The decision depends only on the stamps
and the arrival order of the messages (never on wall time), so a replay gives the same order
however fast it runs.

A message that arrives more than ``window`` behind the newest one released is *late*: it is
refused (:meth:`push` returns False) and counted by the caller. The buffer is bounded by
``capacity`` messages; beyond it the oldest is released early.
"""
from __future__ import annotations

import bisect
import itertools
from collections.abc import Iterator
from typing import Generic, TypeVar

__all__ = ['ReorderBuffer']

T = TypeVar('T')


class ReorderBuffer(Generic[T]):
    """Hold stamped items and release them in stamp order.

    Args:
        window: how far (s, message time) a message may arrive behind a newer one and still be
            put in order; 0 releases every message at once (a single source).
        capacity: items held at most; the oldest is released early beyond it.
    """

    def __init__(self, window: float, capacity: int = 1000) -> None:
        if not window >= 0.0:
            raise ValueError(f'window must be >= 0 s, got {window!r}')
        if capacity < 1:
            raise ValueError(f'capacity must be >= 1, got {capacity!r}')
        self.window = float(window)
        self.capacity = int(capacity)
        self._keys: list[tuple[float, int]] = []      # (stamp, arrival number), sorted
        self._items: dict[int, T] = {}
        self._arrivals = itertools.count()
        self._newest = float('-inf')                  # newest stamp that arrived
        self._released = float('-inf')                # newest stamp released
        self.reordered = 0                            # items that arrived behind a newer one

    def __len__(self) -> int:
        return len(self._keys)

    @property
    def released_until(self) -> float:
        """Stamp of the newest item released, s (-inf before the first)."""
        return self._released

    def push(self, stamp: float, item: T) -> bool:
        """Hold ``item``; False (and nothing held) when it comes too late to be put in order."""
        if stamp < self._released:
            return False
        if stamp < self._newest:
            self.reordered += 1
        self._newest = max(self._newest, stamp)
        arrival = next(self._arrivals)
        bisect.insort(self._keys, (stamp, arrival))
        self._items[arrival] = item
        return True

    def pop_ready(self, until: float = float('inf')) -> Iterator[tuple[float, T]]:
        """Release, in stamp order, the items nothing older can precede any more (stamped at
        least ``window`` before the newest arrival), or beyond ``capacity``, and at most up to
        stamp ``until`` (for example, how far the odometry reaches)."""
        while self._keys:
            stamp, arrival = self._keys[0]
            certain = stamp <= self._newest - self.window or len(self._keys) > self.capacity
            if not certain or stamp > until:
                return
            yield self._take()

    def pop_all(self, until: float = float('inf')) -> Iterator[tuple[float, T]]:
        """Release every held item up to stamp ``until`` in stamp order (end of data)."""
        while self._keys and self._keys[0][0] <= until:
            yield self._take()

    def pop_oldest(self) -> tuple[float, T]:
        """Release the oldest item whatever the window (for a caller's own bound)."""
        return self._take()

    def clear(self) -> None:
        """Forget every held item and the stamps seen."""
        self._keys.clear()
        self._items.clear()
        self._newest = self._released = float('-inf')

    def _take(self) -> tuple[float, T]:
        stamp, arrival = self._keys.pop(0)
        self._released = max(self._released, stamp)
        return stamp, self._items.pop(arrival)
