"""``<node> --help``: a node's parameters from their declared descriptors, without starting it.

Nothing here creates a node or touches a ROS graph: the text comes from each
:class:`~pedsem_ros.nodes.base.Param`'s ``ParameterDescriptor`` (type, description, range,
read-only) and its default, so it is exactly what the running node declares.
"""
from __future__ import annotations

import importlib
from collections.abc import Sequence

from rclpy.parameter import Parameter

from .base import PedsemNode

__all__ = ['wants_help', 'parameter_help']


def wants_help(args: Sequence[str]) -> bool:
    """``-h`` or ``--help`` among the node's own arguments (before any ``--ros-args``)."""
    own = list(args[1:])
    if '--ros-args' in own:
        own = own[:own.index('--ros-args')]
    return '-h' in own or '--help' in own


def _range(descriptor) -> str:
    for ranges in (descriptor.floating_point_range, descriptor.integer_range):
        if ranges:
            return f', range {ranges[0].from_value:g} .. {ranges[0].to_value:g}'
    return ''


def parameter_help(cls: type[PedsemNode], program: str | None = None) -> str:
    """The usage and every declared parameter of ``cls``: name, type, default, range, description."""
    module = importlib.import_module(cls.__module__)
    summary = (module.__doc__ or cls.__doc__ or '').strip().splitlines()[0] if (module.__doc__ or cls.__doc__) else ''
    program = program or cls.NODE_NAME
    lines = [summary, '',
             f'usage: {program} [--ros-args [--params-file FILE] [-p NAME:=VALUE] [-r FROM:=TO] ...]', '',
             f'parameters of {cls.NODE_NAME}'
             + (f' (defaults in config/{cls.CONFIG_NAME}.yaml, loaded first):' if cls.CONFIG_NAME else ':')]
    for param in cls.PARAMETERS:
        descriptor = param.descriptor()
        kind = Parameter.Type(descriptor.type).name.lower().replace('_', ' ')
        flags = (', read-only' if descriptor.read_only else '') + _range(descriptor)
        lines.append(f'  {param.name} ({kind}, default {param.default!r}{flags})')
        lines.append(f'      {param.description}')
    return '\n'.join(lines) + '\n'
