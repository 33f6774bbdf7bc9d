"""Pacing for offline replay: as fast as the nodes keep up, and never a dropped message.

Every :class:`~pedsem_ros.nodes.base.PedsemNode` counts, per resolved topic, the messages it
has published and the messages whose callbacks have finished. The graph is *quiescent* when,
for every topic that nodes in the graph subscribe to, each published message has been
processed by every subscription. The player publishes one bag message, then spins the executor
until the graph is quiescent again. Everything the message caused downstream is processed
before the next message goes out, so no queue ever overflows, whatever the QoS depth. It also
makes replay deterministic: the order in which callbacks run no longer depends on middleware
timing.

Work a node does outside its callbacks (the detector's engine in a helper process) is counted
too (``background_started`` / ``background_finished``). The player may run ahead of it by some
messages (``wait(..., background=N)``): the helper detects while the graph handles the next
messages, and the nodes downstream order their input by stamps, not by arrival. It may also run
ahead by at most so much simulated time (``max_lag``): the oldest unfinished piece must have
started at most that long before the player's clock, so that its results still find the
odometry the nodes keep (a few seconds), however slow the sensors' rate. Before anything that
needs the whole stream (flushing the aggregator, learning) the player waits for all of it.

The player need not wait after every message: it publishes an :class:`OrderedBatch` and then
waits once. The executor may run the callbacks of messages published together in its own
order across subscriptions (rclpy's EventsExecutor takes a subscription's queued messages
together), so a batch never gives one node messages on two topics: every node still gets its
inputs in bag order.

Latched depth-1 topics (maps) are excluded. There a newer message replaces an older one by
design, so a count cannot say when they are done. The replay session synchronises them
explicitly at the end.
"""
from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable, Iterable

from rclpy.executors import Executor
from rclpy.task import Future

from ..nodes.base import PedsemNode, deliveries

__all__ = ['ReplayStall', 'Quiescence', 'OrderedBatch']


class ReplayStall(RuntimeError):
    """The graph stopped processing messages (a node hangs, or a QoS mismatch blocks delivery)."""


class Quiescence:
    """Tracks published-vs-processed counts over a set of nodes.

    It listens to the nodes' message accounting (:attr:`PedsemNode.io_listeners`) and keeps,
    per topic, the deliveries still outstanding and the number of topics with any: deciding
    whether the graph is quiescent costs O(1), however many nodes and topics there are.
    :meth:`close` stops listening.
    """

    def __init__(self, nodes: Iterable[PedsemNode], ignore_topics: Iterable[str] = (),
                 clock_ns: Callable[[], int] = lambda: 0) -> None:
        self.nodes = [n for n in nodes if isinstance(n, PedsemNode)]
        self.clock_ns = clock_ns            # simulated time (ns): when background work started
        self.ignore_topics = set(ignore_topics)
        self.spins = 0
        # Subscriptions are made in the nodes' constructors: count them once, per topic.
        self._subscribers: dict[str, int] = collections.Counter(
            t for n in self.nodes for t in n.subscribed_topics if t not in self.ignore_topics)
        self._lock = threading.Lock()
        self._idle: Future | None = None   # completed when the graph becomes quiescent
        self._background = 0                # background work started and not finished
        self._background_allowed = 0        # how much of it ``_idle`` may leave unfinished
        # Start times (clock_ns) of the unfinished background work, oldest first (a helper
        # finishes its jobs in the order they came), and the earliest one ``_idle`` may leave.
        self._background_since: collections.deque[int] = collections.deque()
        self._background_not_before: int | None = None
        with self._lock:
            for node in self.nodes:
                node.io_listeners.append(self)
            # Deliveries outstanding per topic (negative: more processed than this graph published).
            self._outstanding = {t: exp - got for t, (exp, got) in self._counts().items()}
            self._busy_topics = sum(1 for v in self._outstanding.values() if v > 0)

    def close(self) -> None:
        """Stop listening to the nodes."""
        for node in self.nodes:
            if self in node.io_listeners:
                node.io_listeners.remove(self)

    # Called by the nodes, from whichever thread publishes or runs the callback.
    def published(self, topic: str) -> None:
        subscribers = self._subscribers.get(topic)
        if subscribers:
            with self._lock:
                before = self._outstanding[topic]
                self._outstanding[topic] = before + subscribers
                if before <= 0 < before + subscribers:
                    self._busy_topics += 1

    def processed(self, topic: str) -> None:
        if topic in self._subscribers:
            idle = None
            with self._lock:
                before = self._outstanding[topic]
                self._outstanding[topic] = before - 1
                if before == 1:
                    self._busy_topics -= 1
                    idle = self._settled_idle()
            if idle is not None:
                idle.set_result(True)

    def background_started(self) -> None:
        started = self.clock_ns()
        with self._lock:
            self._background += 1
            self._background_since.append(started)

    def background_finished(self) -> None:
        with self._lock:
            self._background -= 1
            if self._background_since:
                self._background_since.popleft()
            idle = self._settled_idle()
        if idle is not None:
            idle.set_result(True)

    def _settled_idle(self) -> Future | None:
        """Under the lock: the waiting future, taken, if the graph is now settled enough for it."""
        if self._idle is not None and self._busy_topics == 0 and self._background_settled():
            idle, self._idle = self._idle, None
            return idle
        return None

    def _background_settled(self) -> bool:
        """Under the lock: at most the allowed background work unfinished, none of it too old."""
        if self._background > self._background_allowed:
            return False
        since, not_before = self._background_since, self._background_not_before
        return not_before is None or not since or since[0] >= not_before

    @property
    def quiescent(self) -> bool:
        """Whether every published message has been processed by every subscription."""
        return self._busy_topics == 0

    def _counts(self) -> dict[str, tuple[int, int]]:
        """``{topic: (expected, processed)}`` from the nodes' counters."""
        return deliveries(self.nodes, self.ignore_topics)

    def missing(self) -> dict[str, tuple[int, int]]:
        """``{topic: (expected, processed)}`` for every topic that still has messages in flight."""
        return {t: (exp, got) for t, (exp, got) in self._counts().items() if got < exp}

    @property
    def background(self) -> int:
        """Background work started and not yet finished."""
        return self._background

    def wait(self, executor: Executor, timeout: float = 60.0, background: int = 0,
             max_lag: float | None = None) -> None:
        """Spin ``executor`` until nothing is in flight and at most ``background`` pieces of
        background work are unfinished, none started more than ``max_lag`` s (simulated time)
        before now; :class:`ReplayStall` after ``timeout`` s.

        The executor runs callbacks until a future completes, which :meth:`processed` (or
        :meth:`background_finished`) completes when the graph has settled: one call into the
        executor, not one per callback.
        """
        with self._lock:
            self._background_allowed = background
            self._background_not_before = None if max_lag is None else self.clock_ns() - int(max_lag * 1e9)
            if self._busy_topics == 0 and self._background_settled():
                return
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                detail = ', '.join(f'{t}: {got}/{exp}' for t, (exp, got) in sorted(self.missing().items()))
                if not self._background_settled():
                    detail = ', '.join(filter(None, [detail, f'{self._background} messages in a helper process']))
                raise ReplayStall(f'the node graph stopped processing messages for {timeout:.0f} s '
                                  f'(processed/expected: {detail})')
            idle = Future()
            with self._lock:
                if self._busy_topics == 0 and self._background_settled():
                    return
                self._idle = idle
            executor.spin_until_future_complete(idle, timeout_sec=remaining)
            self.spins += 1


class OrderedBatch:
    """Bag messages published together before one wait, without reordering any node's inputs.

    ``subscribers`` maps each topic to the names of the nodes subscribing to it. A message on
    ``topic`` fits the batch if the batch holds fewer than ``limit`` messages and no node that
    subscribes to ``topic`` has a message of another topic in it. ``/clock`` is not batched
    (the player publishes it between messages); only stamps taken from a node's clock can see
    a tick earlier or later.
    """

    def __init__(self, subscribers: dict[str, Iterable[str]], limit: int) -> None:
        self._subscribers = {topic: tuple(names) for topic, names in subscribers.items()}
        self.limit = int(limit)
        self.messages: list = []
        self._topic_of: dict[str, str] = {}    # node name -> its topic in this batch

    def fits(self, topic: str) -> bool:
        """Whether a message on ``topic`` may join the batch."""
        if len(self.messages) >= self.limit:
            return False
        return all(self._topic_of.get(name, topic) == topic for name in self._subscribers.get(topic, ()))

    def add(self, topic: str, message: object) -> None:
        for name in self._subscribers.get(topic, ()):
            self._topic_of[name] = topic
        self.messages.append(message)

    def take(self) -> list:
        """The batch's messages; the batch is empty again."""
        messages, self.messages = self.messages, []
        self._topic_of = {}
        return messages
