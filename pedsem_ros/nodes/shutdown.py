"""A shutdown that loses nothing: stop on SIGINT or SIGTERM, then flush the graph in pipeline order.

rclpy's own signal handler shuts the context down as soon as Ctrl-C arrives, before any node
could publish what it still holds. ``pedsem live`` and every ``*_node`` executable therefore
initialise rclpy without its handlers and install :class:`StopSignal` instead: a signal only
asks the spin loop to stop. The context stays valid while :func:`shutdown_in_order` walks the
nodes from the first stage to the last. Each node in turn waits until everything the nodes
before it published has been processed (:func:`drain`), stops taking input
(``close_inputs``), waits for its own helper process to finish (the executor spins meanwhile,
so its results reach the next node), and runs its ``on_shutdown`` hook: the detector publishes what it holds and
its helper finishes, the tracker processes its held detections, the global frame releases its
held messages, and the aggregator completes and stores every open track and closes its store.

A hook that fails is logged in one line and the others still run. Waiting is bounded by a
deadline (a node that hangs must not keep the vehicle's computer from shutting down); messages
sent from outside the graph on its internal topics can end a wait early.
"""
from __future__ import annotations

import collections
import signal
import threading
import time
from types import FrameType
from typing import Sequence

from rclpy.context import Context
from rclpy.executors import Executor

from .base import PedsemNode, latched_map

__all__ = ['StopSignal', 'spin_until_stopped', 'drain', 'shutdown_in_order']

#: Seconds one spin may block before the loop looks at the stop request again.
SPIN_STEP = 0.1


class StopSignal:
    """While entered, SIGINT and SIGTERM set :attr:`event` (and name the signal) instead of
    raising; the previous handlers come back on exit. A second SIGINT raises KeyboardInterrupt,
    for a user who does not want to wait for the flush."""

    def __init__(self, signals: Sequence[signal.Signals] = (signal.SIGINT, signal.SIGTERM)) -> None:
        self.event = threading.Event()
        self.received: str | None = None
        self._signals = tuple(signals)
        self._previous: dict[signal.Signals, object] = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.event.is_set() and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.received = signal.Signals(signum).name
        self.event.set()

    def __enter__(self) -> 'StopSignal':
        if threading.current_thread() is threading.main_thread():
            for sig in self._signals:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)  # type: ignore[arg-type]
        self._previous = {}


def spin_until_stopped(executor: Executor, stop: threading.Event, context: Context | None = None) -> None:
    """Spin ``executor`` until ``stop`` is set or ``context`` is shut down."""
    while not stop.is_set() and (context is None or context.ok()):
        executor.spin_once(timeout_sec=SPIN_STEP)


def _in_flight(nodes: Sequence[PedsemNode]) -> dict[str, tuple[int, int]]:
    """``{topic: (expected deliveries, processed)}`` of the nodes' topics still in flight: topics a
    node publishes and nodes subscribe to, but not the latched maps (the latest replaces the rest)."""
    subscribers = collections.Counter(t for n in nodes for t in n.subscribed_topics)
    latched = {p.topic_name for n in nodes for p in n.publishers if latched_map(p.qos_profile)}
    expected: collections.Counter[str] = collections.Counter()
    processed: collections.Counter[str] = collections.Counter()
    for node in nodes:
        inputs, outputs = node.io_snapshot()
        for topic, count in outputs.items():
            if subscribers[topic] and topic not in latched:
                expected[topic] += count * subscribers[topic]
        processed.update(inputs)
    return {t: (e, processed[t]) for t, e in expected.items() if processed[t] < e}


def drain(executor: Executor, nodes: Sequence[PedsemNode], deadline: float) -> dict[str, tuple[int, int]]:
    """Spin until the nodes' background work (a helper process) is finished and every message
    they published to each other is processed, or until ``deadline`` (``time.monotonic()``);
    returns what is still in flight (empty when done)."""
    while True:
        missing = _in_flight(nodes)
        for node in nodes:
            if node.background_pending:
                missing[f'{node.get_name()} (helper process)'] = (node.background_pending, 0)
        if not missing or time.monotonic() >= deadline:
            return missing
        executor.spin_once(timeout_sec=0.01)


def shutdown_in_order(executor: Executor, nodes: Sequence[PedsemNode], timeout: float = 30.0) -> list[str]:
    """Flush ``nodes`` (pipeline order) through the graph, one after another; returns the problems
    met (hooks that failed, messages still in flight at the deadline), each logged in one line."""
    deadline = time.monotonic() + timeout
    problems: list[str] = []
    def settle(stage: str) -> None:
        missing = drain(executor, nodes, deadline)
        if missing:
            problems.append(f'{stage}: still in flight after {timeout:.0f} s: '
                            + ', '.join(f'{t} {got}/{exp}' for t, (exp, got) in sorted(missing.items())))
            nodes[0].get_logger().error(problems[-1])

    for node in nodes:
        settle(f'before {node.get_name()} stops')     # what the nodes before it sent has reached it
        with node.callback_lock:
            node.close_inputs()
        settle(f'{node.get_name()} closed')           # its own helper's last results are through
        with node.callback_lock:
            try:
                node.on_shutdown()
            except Exception as err:  # noqa: BLE001 - the nodes after it must still flush
                problems.append(f'{node.get_name()}: on_shutdown failed: {type(err).__name__}: {err}')
                node.get_logger().error(problems[-1])
    settle('after the last node')
    for node in nodes:
        if node.error_counts:
            node.get_logger().warning('rejected inputs: ' + ', '.join(
                f'{reason} {count}' for reason, count in node.error_counts.most_common()))
    return problems
