"""A recorder node: writes every message of the chosen topics, serialised, to an mcap bag."""
from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from ..bag import BagWriter
from ..nodes.base import PedsemNode
from ..nodes.qos import STREAM_QOS

__all__ = ['RecorderNode']


class RecorderNode(PedsemNode):
    """Subscribes raw (no deserialisation) and records each message at ``clock_ns()`` (ns).

    ``clock_ns`` defaults to the node clock; ``pedsem replay`` passes the player's simulated time.
    """

    NODE_NAME = 'recorder'

    def __init__(self, path: str | Path, topics: Iterable[tuple[str, str, type]], latched: Iterable[str] = (),
                 clock_ns: Callable[[], int] | None = None, **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self._clock_ns = clock_ns if clock_ns is not None else lambda: self.get_clock().now().nanoseconds
        topics = list(topics)
        self._writer = BagWriter(path, storage='mcap', latched=[self.resolve_topic_name(t) for t in latched] + ['/tf_static'])
        self.recorded = 0
        for topic, msgtype, msg_class in topics:
            resolved = self.resolve_topic_name(topic)
            self._writer.add_topic(resolved, msgtype)
            self.create_subscription(msg_class, topic, self._make_callback(resolved, msgtype), STREAM_QOS, raw=True)

    def _make_callback(self, topic: str, msgtype: str):
        def record(data: bytes) -> None:
            if self._writer is None:
                return
            self._writer.write_raw(topic, msgtype, data, self._clock_ns())
            self.recorded += 1
        return record

    def record_raw(self, topic: str, msgtype: str, data: bytes, t_ns: int | None = None) -> None:
        """Record CDR bytes the session made itself (``/tf``), at ``t_ns`` or the current clock."""
        if self._writer is not None:
            self._writer.write_raw(topic, msgtype, data, self._clock_ns() if t_ns is None else t_ns)
            self.recorded += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def on_shutdown(self) -> None:
        self.close()
