"""Pacing for offline replay: as fast as the nodes keep up, and never a dropped message.

Every :class:`~pedsem_ros.nodes.base.PedsemNode` counts, per resolved topic, the messages it
has published and the messages whose callbacks have finished. The graph is *quiescent* when,
for every topic that nodes in the graph subscribe to, each published message has been
processed by every subscription. The player publishes one bag message, then spins the executor
until the graph is quiescent again. Everything the message caused downstream is processed
before the next message goes out, so no queue ever overflows, whatever the QoS depth. It also
makes replay deterministic: the order in which callbacks run no longer depends on middleware
timing.

Latched depth-1 topics (maps) are excluded. There a newer message replaces an older one by
design, so a count cannot say when they are done. The replay session synchronises them
explicitly at the end.
"""
from __future__ import annotations

import collections
import time
from typing import Iterable

from rclpy.executors import Executor

from ..nodes.base import PedsemNode

__all__ = ['ReplayStall', 'Quiescence']


class ReplayStall(RuntimeError):
    """The graph stopped processing messages (a node hangs, or a QoS mismatch blocks delivery)."""


class Quiescence:
    """Tracks published-vs-processed counts over a set of nodes."""

    def __init__(self, nodes: Iterable[PedsemNode], ignore_topics: Iterable[str] = ()) -> None:
        self.nodes = [n for n in nodes if isinstance(n, PedsemNode)]
        self.ignore_topics = set(ignore_topics)
        self.spins = 0
        # Subscriptions are made in the nodes' constructors: count them once, per topic.
        self._subscribers: dict[str, int] = collections.Counter(
            t for n in self.nodes for t in n.subscribed_topics if t not in self.ignore_topics)

    def missing(self) -> dict[str, tuple[int, int]]:
        """``{topic: (expected, processed)}`` for every topic that still has messages in flight."""
        inputs: dict[str, int] = dict.fromkeys(self._subscribers, 0)
        outputs: dict[str, int] = dict.fromkeys(self._subscribers, 0)
        for node in self.nodes:
            node_inputs, node_outputs = node.io_snapshot()
            for topic, count in node_inputs.items():
                if topic in inputs:
                    inputs[topic] += count
            for topic, count in node_outputs.items():
                if topic in outputs:
                    outputs[topic] += count
        out = {}
        for topic, subscribers in self._subscribers.items():
            expected = outputs[topic] * subscribers
            if inputs[topic] < expected:
                out[topic] = (expected, inputs[topic])
        return out

    def wait(self, executor: Executor, timeout: float = 60.0, step: float = 0.002) -> None:
        """Spin ``executor`` until nothing is in flight; :class:`ReplayStall` after ``timeout`` s."""
        deadline = None
        while True:
            pending = self.missing()
            if not pending:
                return
            now = time.monotonic()
            if deadline is None:
                deadline = now + timeout
            elif now > deadline:
                detail = ', '.join(f'{t}: {got}/{exp}' for t, (exp, got) in sorted(pending.items()))
                raise ReplayStall(f'the node graph stopped processing messages for {timeout:.0f} s '
                                  f'(processed/expected: {detail})')
            executor.spin_once(timeout_sec=step)
            self.spins += 1
