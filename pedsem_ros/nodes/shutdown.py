"""A shutdown that loses nothing: stop on SIGINT or SIGTERM, then flush the graph in pipeline order.

rclpy's own signal handler shuts the context down as soon as Ctrl-C arrives, before any node
could publish what it still holds. ``pedsem live`` and every ``*_node`` executable therefore
initialise rclpy without its handlers and install :class:`StopSignal` instead: a signal only
asks the spin loop to stop. The context stays valid while :func:`shutdown_in_order` walks the
nodes from the first stage to the last. Each node in turn waits until everything the nodes
before it published has been processed (:func:`drain`), stops taking input
(``close_inputs``), waits for its own helper process to finish (the executor spins meanwhile,
so its results reach the next node), and runs its ``on_shutdown`` hook: the detector publishes
what waits for an image, the tracker processes its held detections, the global frame releases
its held messages, and the aggregator completes and stores every open track and closes its store.

A hook that fails is logged in one line and the others still run. Waiting is bounded by a
deadline, and gives up on messages that make no progress for :data:`STALL` s (the middleware
lost them: a node that hangs, or a full reader history, must not keep the vehicle's computer
from shutting down); those are reported as undelivered. Messages sent from outside the graph on
its internal topics can end a wait early.
"""
from __future__ import annotations

import dataclasses
import signal
import threading
import time
from collections.abc import Mapping, Sequence
from types import FrameType

from rclpy.executors import Executor

from .base import PedsemNode, deliveries, latched_map

__all__ = ['StopSignal', 'spin_until_stopped', 'drain', 'shutdown_in_order', 'ShutdownReport']

#: Seconds one spin may block before the loop looks at the stop request again.
SPIN_STEP = 0.1
#: Seconds without a delivery after which a wait for messages in flight gives them up as lost.
STALL = 2.0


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

    def __enter__(self) -> StopSignal:
        if threading.current_thread() is threading.main_thread():
            for sig in self._signals:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)  # type: ignore[arg-type]
        self._previous = {}


def spin_until_stopped(executor: Executor, stop: threading.Event) -> None:
    """Spin ``executor`` until ``stop`` is set (or ROS is shut down: ExternalShutdownException)."""
    while not stop.is_set():
        executor.spin_once(timeout_sec=SPIN_STEP)


def _in_flight(nodes: Sequence[PedsemNode]) -> dict[str, tuple[int, int]]:
    """``{topic: (expected deliveries, processed)}`` of the nodes' messages to each other still in
    flight, but on the latched maps (the latest replaces the rest)."""
    latched = {p.topic_name for n in nodes for p in n.publishers if latched_map(p.qos_profile)}
    return {t: (exp, got) for t, (exp, got) in deliveries(nodes, latched).items() if got < exp}


def drain(executor: Executor, nodes: Sequence[PedsemNode], deadline: float, stall: float = STALL,
          lost: Mapping[str, int] | None = None) -> dict[str, int]:
    """Spin until the nodes' background work (a helper process) is finished and every message
    they published to each other is processed, but ``lost`` (known undelivered, per topic).

    Returns what is still missing, per topic (empty when done), at ``deadline``
    (``time.monotonic()``) or after ``stall`` s without progress: a message the middleware lost
    (a full reader history) never arrives, and the shutdown must not wait for it."""
    lost = lost or {}
    last, progress_at = None, time.monotonic()
    while True:
        missing = {t: exp - got - lost.get(t, 0) for t, (exp, got) in _in_flight(nodes).items()}
        missing = {t: n for t, n in missing.items() if n > 0}
        for node in nodes:
            if node.background_pending:
                missing[f'{node.get_name()} (helper process)'] = node.background_pending
        now = time.monotonic()
        if missing != last:
            last, progress_at = missing, now
        if not missing or now >= deadline or now - progress_at >= stall:
            return missing
        executor.spin_once(timeout_sec=0.01)


@dataclasses.dataclass
class ShutdownReport:
    """What :func:`shutdown_in_order` met: ``problems`` (hooks that failed, helpers that did not
    finish: something was lost in the shutdown) and ``undelivered`` (messages per topic that a
    node published and the others never received: lost by the middleware, before the shutdown
    or during it)."""

    problems: list[str] = dataclasses.field(default_factory=list)
    undelivered: dict[str, int] = dataclasses.field(default_factory=dict)


def shutdown_in_order(executor: Executor, nodes: Sequence[PedsemNode], timeout: float = 30.0,
                      spin: bool = True) -> ShutdownReport:
    """Flush ``nodes`` (pipeline order) through the graph, one after another; each problem and
    the undelivered messages are logged in one line. ``spin=False`` (ROS already shut down): the
    hooks run without waiting for deliveries."""
    deadline = time.monotonic() + timeout
    report = ShutdownReport()
    logger = nodes[0].get_logger() if nodes else None

    def settle() -> None:
        if not spin:
            return
        for topic, count in drain(executor, nodes, deadline, lost=report.undelivered).items():
            if topic.endswith('(helper process)'):
                report.problems.append(f'{topic}: {count} jobs unfinished after {timeout:.0f} s')
                logger.error(report.problems[-1])
            else:
                report.undelivered[topic] = report.undelivered.get(topic, 0) + count

    for node in nodes:
        settle()                    # what the nodes before it sent has reached it
        with node.callback_lock:
            node.close_inputs()
        settle()                    # its own helper's last results are through
        with node.callback_lock:
            try:
                node.on_shutdown()
            except Exception as err:  # noqa: BLE001 - the nodes after it must still flush
                report.problems.append(f'{node.get_name()}: on_shutdown failed: {type(err).__name__}: {err}')
                node.get_logger().error(report.problems[-1])
    settle()
    if report.undelivered and logger is not None:
        logger.warning('messages published in the graph and never received (lost by the middleware): '
                       + ', '.join(f'{t} {n}' for t, n in sorted(report.undelivered.items())))
    for node in nodes:
        if node.error_counts:
            node.get_logger().warning('rejected inputs: ' + ', '.join(
                f'{reason} {count}' for reason, count in node.error_counts.most_common()))
    return report
