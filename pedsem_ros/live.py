"""``pedsem live``: every node in one process on one executor (the vehicle set-up).

Each node reads its section of the parameter file (``config/golf_cart.yaml`` documents the
golf-cart stack: topic names, frames, extrinsics). On Ctrl-C (SIGINT) or SIGTERM the nodes are
flushed in pipeline order while ROS is still up (:mod:`pedsem_ros.nodes.shutdown`): the
detector's held detections reach the tracker, the tracker's held detections and the global
frame's held messages reach the aggregator, which completes, stores and closes; the semantic
mapper saves its latest maps. Then every node is destroyed.
"""
from __future__ import annotations

import importlib
from collections.abc import Sequence
from pathlib import Path

from .nodes.base import PedsemNode
from .nodes.compose import GraphStartError, NodeGraph, run_graph
from .nodes.param_file import ParamFileError, check_params_file

__all__ = ['LiveError', 'NODES', 'run_live', 'node_class']


class LiveError(RuntimeError):
    """``pedsem live`` cannot start (unknown node, missing parameter file, bad parameters)."""


#: node name -> "module:Class", in pipeline order.
NODES: dict[str, str] = {
    'detector': 'pedsem_ros.nodes.detector:DetectorNode',
    'tracker': 'pedsem_ros.nodes.tracker:TrackerNode',
    'global_frame': 'pedsem_ros.nodes.global_frame:GlobalFrameNode',
    'aggregator': 'pedsem_ros.nodes.aggregator:AggregatorNode',
    'activity_learner': 'pedsem_ros.nodes.activity_learner:ActivityLearnerNode',
    'semantic_mapper': 'pedsem_ros.nodes.semantic_mapper:SemanticMapperNode',
}


def node_class(name: str) -> type[PedsemNode]:
    if name not in NODES:
        raise LiveError(f'unknown node {name!r}; nodes are {list(NODES)}')
    module_name, class_name = NODES[name].split(':')
    return getattr(importlib.import_module(module_name), class_name)


def run_live(params_file: Path | None = None, node_names: Sequence[str] | None = None, threads: int | None = None,
             ros_args: Sequence[str] = ()) -> int:
    """Start the chosen nodes (all by default) and spin until Ctrl-C or shutdown."""
    classes = [node_class(n) for n in (node_names or list(NODES))]
    args = ['pedsem']
    if params_file is not None:
        try:
            check_params_file(Path(params_file), [node_class(n) for n in NODES])  # any node's section
        except ParamFileError as err:
            raise LiveError(str(err)) from err
        args += ['--ros-args', '--params-file', str(params_file)]
    extra = [a for a in ros_args if a != '--']
    if extra:
        args += (['--ros-args'] if extra[0] != '--ros-args' else []) + extra

    def started(graph: NodeGraph) -> None:
        graph.nodes[0].get_logger().info(f'pedsem live: running {", ".join(n.get_name() for n in graph.nodes)}')

    try:
        # One thread by default: rclpy's MultiThreadedExecutor loses a third of the messages at the
        # golf cart's sensor rates (bench/bench_live_delivery.py); the heavy work is in helpers.
        return run_graph(classes, args, multithreaded=threads is not None and threads > 1, num_threads=threads,
                         started=started)
    except GraphStartError as err:
        raise LiveError(f'cannot start the nodes: {err}') from err
