"""Approximate-time pairing of two message streams (what ``message_filters`` users expect).

Each stream delivers stamped items in increasing stamp order. A pair is emitted as soon as it
is certain. Two items pair when each is the other's nearest neighbour in time, their stamps
differ by at most ``slop``, and no item still to come could be nearer. Every item is used at
most once, and pairs come out in increasing time. An item that can no longer find a partner is
dropped and counted. The pending queues are bounded.
"""
from __future__ import annotations

import collections
from typing import Any, Generic, TypeVar

__all__ = ['ApproximateTimePairer']

A = TypeVar('A')
B = TypeVar('B')


class ApproximateTimePairer(Generic[A, B]):
    """Pair stream 0 (``add_first``) with stream 1 (``add_second``).

    Args:
        slop: largest stamp difference of a pair, s.
        queue_size: pending items kept per stream; the oldest is dropped beyond it.
    """

    def __init__(self, slop: float, queue_size: int = 10) -> None:
        if slop < 0 or queue_size < 1:
            raise ValueError('slop >= 0 and queue_size >= 1 are required')
        self.slop = float(slop)
        self.queue_size = int(queue_size)
        self._queues: tuple[collections.deque, collections.deque] = (collections.deque(), collections.deque())
        self._latest: list[float | None] = [None, None]
        self.dropped = [0, 0]
        self.rejected_out_of_order = [0, 0]

    def add_first(self, stamp: float, item: A) -> list[tuple[A, B]]:
        """Add an item of stream 0; returns the pairs that became certain."""
        return self._add(0, stamp, item)

    def add_second(self, stamp: float, item: B) -> list[tuple[A, B]]:
        """Add an item of stream 1; returns the pairs that became certain."""
        return self._add(1, stamp, item)

    def pending(self) -> tuple[int, int]:
        return len(self._queues[0]), len(self._queues[1])

    def _add(self, stream: int, stamp: float, item: Any) -> list[tuple[Any, Any]]:
        stamp = float(stamp)
        latest = self._latest[stream]
        if latest is not None and stamp <= latest:
            self.rejected_out_of_order[stream] += 1
            return []
        self._latest[stream] = stamp
        queue = self._queues[stream]
        queue.append((stamp, item))
        while len(queue) > self.queue_size:
            queue.popleft()
            self.dropped[stream] += 1
        return self._drain()

    def _nearest_is_certain(self, stream: int, stamp: float) -> tuple[int | None, bool]:
        """Index in the other queue nearest to ``stamp``, and whether no future item can beat it."""
        other = self._queues[1 - stream]
        best, best_gap = None, float('inf')
        for index, (t, _) in enumerate(other):
            gap = abs(t - stamp)
            if gap < best_gap:
                best, best_gap = index, gap
            elif t > stamp:
                break
        latest = self._latest[1 - stream]
        # A future item of the other stream has a stamp > latest, so it cannot come nearer than
        # (latest - stamp) when latest >= stamp; otherwise it could still arrive arbitrarily near.
        certain = latest is not None and latest >= stamp and (latest - stamp) >= best_gap
        return best, certain

    def _drain(self) -> list[tuple[Any, Any]]:
        pairs: list[tuple[Any, Any]] = []
        first, second = self._queues
        while first and second:
            (ta, a), (tb, b) = first[0], second[0]
            if ta < tb - self.slop:
                first.popleft()
                self.dropped[0] += 1
                continue
            if tb < ta - self.slop:
                second.popleft()
                self.dropped[1] += 1
                continue
            # The earlier head's nearest partner is the other head unless a later item is nearer.
            lead = 0 if ta <= tb else 1
            lead_stamp = ta if lead == 0 else tb
            partner, partner_certain = self._nearest_is_certain(lead, lead_stamp)
            if partner != 0:
                if partner is None or not partner_certain:
                    break
                # The lead's best partner is a later item: the other head can only pair worse.
                self._queues[1 - lead].popleft()
                self.dropped[1 - lead] += 1
                continue
            if not partner_certain:
                break
            follow_stamp = tb if lead == 0 else ta
            back, back_certain = self._nearest_is_certain(1 - lead, follow_stamp)
            if back == 0 and back_certain:
                first.popleft()
                second.popleft()
                pairs.append((a, b))
                continue
            if back is not None and back != 0 and back_certain:
                # The other head prefers a later item of the lead stream: drop the lead head.
                self._queues[lead].popleft()
                self.dropped[lead] += 1
                continue
            break
        return pairs
