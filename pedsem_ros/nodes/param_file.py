"""A ROS parameter file checked against the nodes' declared parameters before anything starts.

rclpy reports a bad file late and at length: malformed YAML or a value out of range is a
traceback from deep inside node construction, and a misspelt parameter name is ignored without
a word. :func:`check_params_file` reads the file first and raises :class:`ParamFileError` with
one line that names the file, the node, the parameter and what is wrong, suggesting the
declared names closest to a misspelt one.
"""
from __future__ import annotations

import difflib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml
from rclpy.parameter import Parameter

from .base import Param, PedsemNode

__all__ = ['ParamFileError', 'check_params_file']

#: Parameters every rclpy node has, beside the declared ones.
_BUILT_IN = frozenset({'use_sim_time', 'start_type_description_service'})


class ParamFileError(ValueError):
    """The parameter file cannot be used (the message is one line)."""


def _suggest(name: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, sorted(choices), n=3, cutoff=0.6)
    return f'; did you mean {", ".join(close)}?' if close else ''


def _type_problem(spec: Param, value: Any) -> str | None:
    """Why ``value`` does not have the type of ``spec``, or None."""
    expected = spec.parameter_type()
    try:
        given = Parameter.Type.from_parameter_value(value)
    except TypeError:
        return f'{value!r} is not a parameter value'
    if given == expected:
        return None
    if expected == Parameter.Type.DOUBLE and given == Parameter.Type.INTEGER:
        return f'{value!r} is an integer, but the parameter is a double: write {float(value)!r}'
    if expected == Parameter.Type.DOUBLE_ARRAY and given == Parameter.Type.INTEGER_ARRAY:
        return f'{value!r} holds integers, but the parameter is a list of doubles: write {[float(v) for v in value]!r}'
    return f'{value!r} is a {given.name.lower()}, but the parameter is a {expected.name.lower()}'


def check_params_file(path: Path, classes: Iterable[type[PedsemNode]]) -> None:
    """Raise :class:`ParamFileError` unless every section of ``path`` is one of ``classes``'
    nodes (or ``/**``) and every value a declared parameter of that node, of its type and range."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except OSError as err:
        raise ParamFileError(f'cannot read the parameter file {path}: {err.strerror or err}') from err
    except yaml.YAMLError as err:
        where = getattr(err, 'problem_mark', None)
        at = f' at line {where.line + 1}, column {where.column + 1}' if where is not None else ''
        problem = getattr(err, 'problem', None) or str(err).splitlines()[0]
        raise ParamFileError(f'{path} is not valid YAML{at}: {problem}') from err
    if document is None:
        return
    nodes = {cls.NODE_NAME: cls for cls in classes}
    if not isinstance(document, dict):
        raise ParamFileError(f'{path}: expected a mapping of node names to {{ros__parameters: ...}}')
    for node_name, section in document.items():
        name = str(node_name).lstrip('/')
        if name != '**' and name not in nodes:
            raise ParamFileError(f'{path}: no node {node_name!r} here{_suggest(name, nodes)} '
                                 f'(nodes: {", ".join(nodes)})')
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ParamFileError(f'{path}: section {node_name!r} needs a ros__parameters mapping')
        specs: dict[str, Param] = {}
        for cls in ([nodes[name]] if name != '**' else nodes.values()):
            specs.update({p.name: p for p in cls.PARAMETERS})
        for key, value in section['ros__parameters'].items():
            if key in _BUILT_IN:
                continue
            spec = specs.get(key)
            if spec is None:
                if name == '**':
                    continue   # a wildcard section may hold parameters of nodes that are not here
                raise ParamFileError(f'{path}: {node_name} has no parameter {key!r}{_suggest(key, specs)}')
            problem = _type_problem(spec, value) or spec.check(value)
            if problem is not None:
                raise ParamFileError(f'{path}: {node_name}.{key}: {problem}')
