"""Run any set of pedsem_ros nodes in one process on one executor (the composition users know)."""
from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import get_default_context

from .base import PedsemNode
from .shutdown import ShutdownReport, StopSignal, shutdown_in_order, spin_until_stopped

__all__ = ['NodeGraph', 'GraphStartError', 'run_graph']

NodeFactory = Callable[..., Node]


class NodeGraph:
    """Create nodes in one context and spin them on one executor.

    Args:
        factories: node classes (or callables) accepting ``context=`` and ``parameter_overrides=``.
        context: the rclpy context (must be initialised); the default context if ``None``.
        parameters: ``{node_name: {param: value}}`` overrides, by the node's name.
        multithreaded: use a ``MultiThreadedExecutor`` (default) instead of a single thread.
        extra_kwargs: more keyword arguments for every factory (for example ``cli_args``).
    """

    def __init__(self, factories: Sequence[NodeFactory], context: Context | None = None,
                 parameters: Mapping[str, Mapping[str, Any]] | None = None, multithreaded: bool = True,
                 num_threads: int | None = None, **extra_kwargs: Any) -> None:
        self.context = context
        self.nodes: list[Node] = []
        parameters = parameters or {}
        try:
            for factory in factories:
                overrides = parameters.get(getattr(factory, 'NODE_NAME', ''), {})
                node = factory(context=context,
                               parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()],
                               **extra_kwargs)
                self.nodes.append(node)
        except BaseException:
            self.destroy()
            raise
        self.executor: Executor = (MultiThreadedExecutor(num_threads=num_threads, context=context) if multithreaded
                                   else SingleThreadedExecutor(context=context))
        for node in self.nodes:
            self.executor.add_node(node)

    def node(self, name: str) -> Node:
        """The node called ``name``."""
        for node in self.nodes:
            if node.get_name() == name:
                return node
        raise KeyError(f'no node {name!r} in the graph ({[n.get_name() for n in self.nodes]})')

    def spin_once(self, timeout_sec: float = 0.01) -> None:
        self.executor.spin_once(timeout_sec=timeout_sec)

    def spin(self) -> None:
        self.executor.spin()

    def shutdown(self, timeout: float = 30.0) -> ShutdownReport:
        """Flush the nodes in pipeline order through the graph (:func:`~.shutdown.shutdown_in_order`),
        then destroy them and the executor; returns what the shutdown met."""
        pedsem_nodes = [n for n in self.nodes if isinstance(n, PedsemNode)]
        context = self.context if self.context is not None else get_default_context()
        try:
            # Shut down from outside, nothing can be published any more: each node still flushes
            # what needs no publishing (the aggregator's store).
            return shutdown_in_order(self.executor, pedsem_nodes, timeout=timeout, spin=context.ok())
        finally:
            self.destroy()

    def destroy(self) -> None:
        executor = getattr(self, 'executor', None)
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        for node in self.nodes:
            node.destroy_node()
        self.nodes = []

    def __enter__(self) -> NodeGraph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()

    def add(self, nodes: Iterable[Node]) -> None:
        for node in nodes:
            self.nodes.append(node)
            self.executor.add_node(node)


class GraphStartError(RuntimeError):
    """The nodes could not be made (a parameter, a model or a file); the message is one line."""


def run_graph(factories: Sequence[NodeFactory], args: list[str], *, multithreaded: bool = False,
              num_threads: int | None = None, started: Callable[[NodeGraph], None] | None = None,
              parameters: Mapping[str, Mapping[str, Any]] | None = None) -> int:
    """Body of ``pedsem live`` and of every node's ``main()``: init rclpy with ``args`` and without
    its signal handlers, make the nodes, spin until SIGINT/SIGTERM or shutdown, then flush them in
    pipeline order and destroy them (:mod:`pedsem_ros.nodes.shutdown`). ``parameters`` are
    :class:`NodeGraph`'s overrides by node name (they win over ``args``). Exit status: 0, 1 when
    the shutdown lost something (a hook failed, a helper did not finish; printed in one line),
    130 for a second Ctrl-C during the flush.
    Raises :class:`GraphStartError` when the nodes cannot be made."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    graph: NodeGraph | None = None
    status = 0
    try:
        with StopSignal() as stop:
            try:
                graph = NodeGraph(factories, multithreaded=multithreaded, num_threads=num_threads,
                                  parameters=parameters)
            except (ValueError, RuntimeError, ParameterException) as err:
                raise GraphStartError(' '.join(str(err).split()) or type(err).__name__) from err
            if started is not None:
                started(graph)
            try:
                spin_until_stopped(graph.executor, stop.event)
            except ExternalShutdownException:
                pass
            if stop.received:
                graph.nodes[0].get_logger().info(f'{stop.received}: flushing every node in pipeline order')
            report, graph = graph.shutdown(), None
            if report.problems:
                status = 1
                print(f'shut down with {len(report.problems)} problem(s): ' + '; '.join(report.problems),
                      file=sys.stderr)
    except KeyboardInterrupt:  # a second Ctrl-C while flushing
        status = 130
    finally:
        if graph is not None:
            graph.destroy()
        rclpy.try_shutdown()
    return status
