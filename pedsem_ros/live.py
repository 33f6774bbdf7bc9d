"""``pedsem live``: every node in one process on one executor (the vehicle set-up).

Each node reads its section of the parameter file (``config/golf_cart.yaml`` documents the
golf-cart stack: topic names, frames, extrinsics). On Ctrl-C (SIGINT) or SIGTERM the nodes are
flushed in pipeline order while ROS is still up (:mod:`pedsem_ros.nodes.shutdown`): the
detector's held detections reach the tracker, the tracker's held detections and the global
frame's held messages reach the aggregator, which completes, stores and closes; the semantic
mapper saves its latest maps. Then every node is destroyed.

Relative file parameters (the store, the road prior, the save directory) are in the data
directory (``--data-dir``, default ``~/.local/share/pedsem``; :mod:`pedsem_ros.live_args`).
Without a road prior the semantic mapper is not started: the graph collects tracks and learns
activity layers on a grid fitted to the tracks, and says so in one line.
"""
from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from .live_args import (
    default_data_dir,
    effective_parameters,
    resolve_data_paths,
    road_prior_problem,
    split_ros_args,
)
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
             ros_args: Sequence[str] = (), data_dir: Path | None = None,
             log: Callable[[str], None] | None = None) -> int:
    """Start the chosen nodes (all by default) and spin until Ctrl-C or shutdown.

    ``ros_args`` are rcl's (``--params-file``, ``-p``, ``-r``, ...); relative file parameters are
    in ``data_dir`` (default :func:`~pedsem_ros.live_args.default_data_dir`), where the ROS log
    goes too unless ``ROS_LOG_DIR`` is set. Without a road prior the semantic mapper is not
    started (one line through ``log`` says so) and the learner's grid fits the tracks.
    """
    say = log or (lambda text: print(text, file=sys.stderr))
    try:
        arguments = split_ros_args(ros_args)
    except ValueError as err:
        raise LiveError(f'--ros-args: {err}') from err
    files = ([Path(params_file)] if params_file is not None else []) + arguments.params_files
    for path in files:
        try:
            check_params_file(path, [node_class(n) for n in NODES])  # any node's section
        except ParamFileError as err:
            raise LiveError(str(err)) from err
    arguments.params_files = files
    data_dir = Path(data_dir).expanduser() if data_dir is not None else default_data_dir()
    parameters = resolve_data_paths(arguments, data_dir)
    names = list(node_names or NODES)
    problem = road_prior_problem(arguments, parameters)
    if problem is not None and node_names is None:
        names.remove('semantic_mapper')
        learner = {**effective_parameters(arguments, 'activity_learner_node'),
                   **parameters.get('activity_learner_node', {})}
        if learner.get('road_map_yaml') and not Path(learner['road_map_yaml']).expanduser().is_file():
            parameters.setdefault('activity_learner_node', {})['road_map_yaml'] = ''   # a grid fitted to the tracks
        store = (parameters.get('aggregator_node', {}).get('store_path')
                 or effective_parameters(arguments, 'aggregator_node').get('store_path') or 'STORE')
        say(f'pedsem live: no road prior ({problem}): collecting tracks and activity layers only; '
            f'the semantic layers need a prior (later: pedsem map {store} --prior DIR --out MAP)')
    classes = [node_class(n) for n in names]
    args = ['pedsem']
    if params_file is not None:   # the files of ros_args follow in it
        args += ['--ros-args', '--params-file', str(params_file)]
    extra = [a for a in ros_args if a != '--']
    if extra:
        args += (['--ros-args'] if extra[0] != '--ros-args' else []) + extra
    if not os.environ.get('ROS_LOG_DIR'):
        os.environ['ROS_LOG_DIR'] = str(data_dir / 'log')   # not ~/.ros/log: everything in one place

    def started(graph: NodeGraph) -> None:
        graph.nodes[0].get_logger().info(f'pedsem live: running {", ".join(n.get_name() for n in graph.nodes)} '
                                         f'(data directory {data_dir})')

    try:
        # One thread by default: rclpy's MultiThreadedExecutor loses a third of the messages at the
        # golf cart's sensor rates (bench/bench_live_delivery.py); the heavy work is in helpers.
        return run_graph(classes, args, multithreaded=threads is not None and threads > 1, num_threads=threads,
                         started=started, parameters=parameters)
    except GraphStartError as err:
        raise LiveError(f'cannot start the nodes: {err}') from err
