"""Run any set of pedsem_ros nodes in one process on one executor (the composition users know)."""
from __future__ import annotations

from typing import Any, Callable, Iterable, Mapping, Sequence

from rclpy.context import Context
from rclpy.executors import Executor, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import get_default_context

from .base import PedsemNode
from .shutdown import shutdown_in_order

__all__ = ['NodeGraph']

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

    def shutdown(self, timeout: float = 30.0) -> list[str]:
        """Flush the nodes in pipeline order through the graph (:func:`~.shutdown.shutdown_in_order`),
        then destroy them and the executor; returns the problems met (empty when nothing was lost)."""
        pedsem_nodes = [n for n in self.nodes if isinstance(n, PedsemNode)]
        context = self.context if self.context is not None else get_default_context()
        problems: list[str] = []
        try:
            if context.ok():
                problems = shutdown_in_order(self.executor, pedsem_nodes, timeout=timeout)
            else:  # shut down from outside: nothing can be published any more
                for node in pedsem_nodes:
                    with node.callback_lock:
                        node.close_inputs()
                        node.on_shutdown()
        finally:
            self.destroy()
        return problems

    def destroy(self) -> None:
        executor = getattr(self, 'executor', None)
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        for node in self.nodes:
            node.destroy_node()
        self.nodes = []

    def __enter__(self) -> 'NodeGraph':
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()

    def add(self, nodes: Iterable[Node]) -> None:
        for node in nodes:
            self.nodes.append(node)
            self.executor.add_node(node)
