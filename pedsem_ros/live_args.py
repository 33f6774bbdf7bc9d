"""What ``pedsem live`` is told: ``--ros-args`` parameters, the data directory, the road prior.

No rclpy here: plain parsing of the arguments rcl would get, and of the parameter files, so that
``pedsem live`` can decide before any node starts

* where relative file parameters point: the data directory (``--data-dir``, default
  ``$XDG_DATA_HOME/pedsem``, else ``~/.local/share/pedsem``), so a shipped parameter file
  names ``completed_tracks.sqlite`` or ``maps/road_map.yaml`` and works on any machine;
* whether there is a road prior: without one (no road links set, or a prior file that does not
  exist) the semantic mapper is not started and the learner fits its grid to the tracks.
"""
from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

__all__ = ['DATA_PATH_PARAMETERS', 'LiveArguments', 'default_data_dir', 'split_ros_args', 'file_parameters',
           'effective_parameters', 'resolve_data_paths', 'road_prior_problem']

#: Parameters that name files or directories, by node: relative values are in the data directory.
DATA_PATH_PARAMETERS: dict[str, tuple[str, ...]] = {
    'aggregator_node': ('store_path',),
    'activity_learner_node': ('store_path', 'road_map_yaml'),
    'semantic_mapper_node': ('road_map_yaml', 'road_links_yaml', 'save_directory'),
}


def default_data_dir(environ: Mapping[str, str] | None = None) -> Path:
    """``$XDG_DATA_HOME/pedsem``, else ``~/.local/share/pedsem`` (the XDG base directory default)."""
    env = os.environ if environ is None else environ
    base = env.get('XDG_DATA_HOME') or os.path.join(env.get('HOME') or os.path.expanduser('~'), '.local', 'share')
    return Path(base) / 'pedsem'


@dataclasses.dataclass
class LiveArguments:
    """The ``--ros-args`` of a command line, split: parameter files, ``-p`` values, the rest (remaps, logging)."""

    params_files: list[Path] = dataclasses.field(default_factory=list)
    #: ``(node name or '', parameter, YAML value text)`` of every ``-p``, in order.
    param_values: list[tuple[str, str, str]] = dataclasses.field(default_factory=list)
    rest: list[str] = dataclasses.field(default_factory=list)


def split_ros_args(ros_args: Sequence[str]) -> LiveArguments:
    """Split ``[--ros-args] ... [--]`` into :class:`LiveArguments`; a malformed one is a ValueError."""
    out = LiveArguments()
    args = list(ros_args)
    i = 0
    while i < len(args):
        arg = args[i]
        if arg in ('--ros-args', '--'):
            i += 1
            continue
        if arg == '--params-file' or arg in ('-p', '--param'):
            if i + 1 >= len(args):
                raise ValueError(f'{arg} needs a value')
            value = args[i + 1]
            if arg == '--params-file':
                out.params_files.append(Path(value))
            else:
                if ':=' not in value:
                    raise ValueError(f'bad parameter {value!r}: expected name:=value')
                name, text = value.split(':=', 1)
                node, _, param = name.rpartition(':')
                out.param_values.append((node.lstrip('/'), param, text))
            i += 2
            continue
        out.rest.append(arg)
        if arg in ('-r', '--remap', '--log-level', '--enclave', '-e') and i + 1 < len(args):
            out.rest.append(args[i + 1])
            i += 1
        i += 1
    return out


def file_parameters(path: Path, node_name: str) -> dict[str, Any]:
    """The values a parameter file gives ``node_name`` (its ``/**`` section, then its own)."""
    try:
        document = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError):
        return {}   # check_params_file reports unreadable files
    values: dict[str, Any] = {}
    if not isinstance(document, dict):
        return values
    for section_name in ('/**', node_name, '/' + node_name):
        section = document.get(section_name)
        if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
            values.update(section['ros__parameters'])
    return values


def effective_parameters(arguments: LiveArguments, node_name: str) -> dict[str, Any]:
    """What the files and the ``-p`` values of ``arguments`` set for ``node_name`` (later wins)."""
    values: dict[str, Any] = {}
    for path in arguments.params_files:
        values.update(file_parameters(path, node_name))
    for node, param, text in arguments.param_values:
        if node in ('', node_name):
            try:
                values[param] = yaml.safe_load(text)
            except yaml.YAMLError:
                values[param] = text
    return values


def resolve_data_paths(arguments: LiveArguments, data_dir: Path) -> dict[str, dict[str, str]]:
    """``{node: {parameter: absolute path}}`` for every relative file parameter set in ``arguments``."""
    resolved: dict[str, dict[str, str]] = {}
    for node_name, names in DATA_PATH_PARAMETERS.items():
        values = effective_parameters(arguments, node_name)
        for name in names:
            value = values.get(name)
            if isinstance(value, str) and value:
                path = Path(value).expanduser()
                if not path.is_absolute():
                    resolved.setdefault(node_name, {})[name] = str(Path(data_dir) / path)
    return resolved


def road_prior_problem(arguments: LiveArguments, resolved: Mapping[str, Mapping[str, str]]) -> str | None:
    """Why the semantic mapper has no road prior (None: it has one): no road links set, or a
    prior file that does not exist. ``resolved`` are :func:`resolve_data_paths`' paths."""
    values = {**effective_parameters(arguments, 'semantic_mapper_node'), **resolved.get('semantic_mapper_node', {})}
    links = values.get('road_links_yaml') or ''
    if not links:
        return 'semantic_mapper_node.road_links_yaml is not set'
    for name in ('road_links_yaml', 'road_map_yaml'):
        value = values.get(name) or ''
        if value and not Path(value).expanduser().is_file():
            return f'semantic_mapper_node.{name} {value} does not exist'
    return None
