"""Test harness for rclpy code: a private context per test, spin helpers with deadlines.

Every test gets its own ``rclpy.Context``, initialised with its own DDS domain id, so that
tests (and concurrent test runs on one machine) do not hear each other. Nothing spins without
a deadline.
"""
from __future__ import annotations

import itertools
import os
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node

__all__ = ['RosHarness', 'next_domain_id', 'Collector']

_counter = itertools.count()


def next_domain_id() -> int:
    """A domain id in 1..200 that differs between consecutive calls and between processes."""
    return 1 + (os.getpid() * 37 + next(_counter) * 11) % 200


class RosHarness:
    """A private context and executor; create nodes with ``context=harness.context``.

    ``executor_class`` is called with ``context=``: ``SingleThreadedExecutor`` by default, or e.g.
    ``rclpy.experimental.EventsExecutor``.
    """

    def __init__(self, domain_id: int | None = None,
                 executor_class: Callable[..., Executor] = SingleThreadedExecutor) -> None:
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.domain_id = next_domain_id() if domain_id is None else domain_id
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.executor = executor_class(context=self.context)
        self._nodes: list[Node] = []

    def node(self, name: str, **kwargs: Any) -> Node:
        """A plain helper node in this context (for test publishers and subscribers)."""
        node = rclpy.create_node(name, context=self.context, **kwargs)
        return self.add(node)

    def add(self, node: Node) -> Node:
        self._nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 5.0, step: float = 0.01) -> bool:
        """Spin until ``predicate()`` is true or ``timeout`` seconds pass; returns the last value."""
        deadline = time.monotonic() + timeout
        while True:
            if predicate():
                return True
            if time.monotonic() >= deadline:
                return bool(predicate())
            self.executor.spin_once(timeout_sec=step)

    def spin_for(self, seconds: float, step: float = 0.01) -> None:
        """Spin for ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=step)

    def shutdown(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        for node in self._nodes:
            node.destroy_node()
        self._nodes = []
        rclpy.try_shutdown(context=self.context)


class Collector:
    """A subscription callback that keeps every message it receives (``collector.messages``)."""

    def __init__(self) -> None:
        self.messages: list[Any] = []

    def __call__(self, msg: Any) -> None:
        self.messages.append(msg)

    def __len__(self) -> int:
        return len(self.messages)

    @property
    def last(self) -> Any:
        return self.messages[-1] if self.messages else None
