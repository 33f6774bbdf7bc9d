"""The bag player node: publishes ``/clock`` and the bag's messages, reliably, into the graph."""
from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ..conversions.cdr import encode_clock
from ..nodes.base import PedsemNode
from ..nodes.qos import MAP_QOS, TRACKS_QOS

__all__ = ['BagPlayerNode']

#: Deep enough that the pacing loop never lets the history overwrite an undelivered message.
_PLAY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
_CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


class BagPlayerNode(PedsemNode):
    """Publishes bag messages on demand (see :mod:`pedsem_ros.replay.engine` for the pacing)."""

    NODE_NAME = 'bag_player'

    def __init__(self, latched_topics: frozenset[str] = frozenset(), track_topics: frozenset[str] = frozenset(),
                 **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self._clock = self.create_publisher(Clock, '/clock', _CLOCK_QOS)
        self._topic_publishers: dict[str, Any] = {}
        self._resolved: dict[str, str] = {}
        self._latched = frozenset(self.resolve_topic_name(t) for t in latched_topics)
        self._tracks = frozenset(self.resolve_topic_name(t) for t in track_topics)
        self.clock_ns: int | None = None

    def publisher_for(self, topic: str, msg_class: type) -> Any:
        topic = self.resolved(topic)  # 'pedestrians/completed_tracks' -> '/pedestrians/...'
        publisher = self._topic_publishers.get(topic)
        if publisher is None:
            qos = MAP_QOS if topic in self._latched else TRACKS_QOS if topic in self._tracks else _PLAY_QOS
            publisher = self.create_publisher(msg_class, topic, qos)
            self._topic_publishers[topic] = publisher
        return publisher

    def resolved(self, topic: str) -> str:
        """The fully qualified name of ``topic`` (resolved once per name)."""
        name = self._resolved.get(topic)
        if name is None:
            name = self._resolved[topic] = self.resolve_topic_name(topic)
        return name

    def publish(self, topic: str, msg: Any) -> None:
        """Publish a message object, or its CDR bytes on a topic made by :meth:`publisher_for`."""
        if isinstance(msg, bytes):
            self._topic_publishers[self.resolved(topic)].publish(msg)
        else:
            self.publisher_for(topic, type(msg)).publish(msg)

    def publish_clock(self, t_ns: int) -> None:
        """Advance simulated time to ``t_ns`` (never backwards)."""
        if self.clock_ns is not None and t_ns <= self.clock_ns:
            return
        self.clock_ns = int(t_ns)
        self._clock.publish(encode_clock(t_ns))   # CDR bytes: no message object per tick
