"""``pedsem node NAME [--ros-args ...]``: run one node, as its ``NAME_node`` executable does.

``pedsem node NAME --help`` prints the node's parameters (type, default, range, description,
from the declared descriptors) without starting it; ``pedsem node --help`` lists the nodes.
"""
from __future__ import annotations

import argparse
import importlib
import sys

EXIT_OK = 0


def add_subcommand(subparsers: argparse._SubParsersAction) -> None:
    from ..live import NODES
    p = subparsers.add_parser('node', add_help=False, help='run one node (NAME --help: its parameters)',
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('name', nargs='?', choices=list(NODES), metavar='NAME', help=f'one of {", ".join(NODES)}')
    p.add_argument('-h', '--help', action='store_true', help='the node\'s parameters (or, without NAME, the nodes)')
    p.set_defaults(func=run, ros_args=[])


def _node_list() -> str:
    from ..live import NODES, node_class
    lines = ['usage: pedsem node NAME [--ros-args ...]   (pedsem node NAME --help: its parameters)', '', 'nodes:']
    for name in NODES:
        cls = node_class(name)
        doc = (importlib.import_module(cls.__module__).__doc__ or '').strip().splitlines()
        lines.append(f'  {name:18s} {doc[0] if doc else cls.NODE_NAME}')
    return '\n'.join(lines) + '\n'


def run(args: argparse.Namespace) -> int:
    from ..live import node_class
    from ..nodes.base import run_node
    from ..nodes.help import parameter_help
    if args.name is None:
        sys.stdout.write(_node_list())
        return EXIT_OK
    cls = node_class(args.name)
    if args.help:
        sys.stdout.write(parameter_help(cls, f'pedsem node {args.name}'))
        return EXIT_OK
    return run_node(cls, [cls.NODE_NAME, *args.ros_args])
